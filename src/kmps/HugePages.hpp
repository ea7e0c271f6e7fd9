#pragma once
// Transparent huge pages under the solver's large host arrays.
//
// The arrays that every step streams through (neighbor lists, the PPE matrix and its slices, the CG's vectors)
// span tens to hundreds of MiB; in pages of 4 KiB each page is a TLB entry, and a TLB miss is dearer still in a
// virtual machine (nested or shadow paging). Where the system's THP mode is "madvise" (Debian's default), Linux
// backs a range with 2 MiB pages only when the program asks: this file asks, for a View that nothing has touched
// yet (allocated WithoutInitializing), before its first touch. On this project's machine, side by side with the
// advice off, the 3D dam break ran 1-5 % faster at 5.9e5 particles, 1-3 % at 89k, the same at 1e4 and 1e6
// (README, Performance).
#include <Kokkos_Core.hpp>

#include <cstdint>
#include <type_traits>

#if defined( __linux__ )
#include <sys/mman.h>
#endif

namespace kmps
{

// Advises huge pages for the whole 2 MiB pages inside v's allocation. Host memory only (HostSpace); no effect
// elsewhere, on other systems, or where the allocation holds no whole huge page. The advice is a hint: a kernel
// that refuses it changes nothing but the speed.
template <class View>
void adviseHugePages( const View& v )
{
#if defined( __linux__ ) && defined( MADV_HUGEPAGE )
    if constexpr ( std::is_same<typename View::memory_space, Kokkos::HostSpace>::value )
    {
        constexpr std::uintptr_t huge = std::uintptr_t( 1 ) << 21;
        const auto begin = reinterpret_cast<std::uintptr_t>( v.data() );
        const auto end = begin + v.span() * sizeof( typename View::value_type );
        const std::uintptr_t first = ( begin + huge - 1 ) & ~( huge - 1 ), last = end & ~( huge - 1 );
        if ( last > first )
            madvise( reinterpret_cast<void*>( first ), last - first, MADV_HUGEPAGE );
    }
#else
    (void)v;
#endif
}

} // namespace kmps
