// libFuzzer target: bytes -> the case reader, as `kmps run` calls it (readCaseText is readCase after the file
// is read), without a solver. A CaseError is the expected answer to bad input; anything else, a crash, a
// sanitizer report or a hang (-timeout) is a bug. A case that is accepted must also resolve to a TOML text that
// reads back to the same case.
#include <kmps/io/Case.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

extern "C" int LLVMFuzzerTestOneInput( const std::uint8_t* data, const std::size_t size )
{
    const std::string text( reinterpret_cast<const char*>( data ), size );
    kmps::Case c;
    try
    {
        c = kmps::readCaseText( text, "fuzz.toml" );
    }
    catch ( const kmps::CaseError& )
    {
        return 0;
    }
    const auto f = kmps::footprint( c );
    (void)kmps::checkMemory( c, false, 1.0e9 );
    const std::string resolved = kmps::resolvedCaseToml( c );
    try
    {
        if ( kmps::resolvedCaseToml( kmps::readCaseText( resolved, "resolved.toml" ) ) != resolved )
        {
            std::fprintf( stderr, "resolved case does not read back to itself:\n%s\n", resolved.c_str() );
            std::abort();
        }
    }
    catch ( const kmps::CaseError& e )
    {
        std::fprintf( stderr, "resolved case refused:\n%s\n%s\n", e.what(), resolved.c_str() );
        std::abort();
    }
    return f.particles > 0.0 ? 0 : 0;
}
