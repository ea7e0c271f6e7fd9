// The MPI tests: every rank runs every test; rank 0 prints gtest's report, the other ranks their failures alone,
// and the exit status is the worst of all ranks'.
#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>
#include <mpi.h>

#include <cstdio>

namespace
{

class RankFailures : public ::testing::EmptyTestEventListener
{
  public:
    explicit RankFailures( const int rank )
        : _rank( rank )
    {
    }
    void OnTestPartResult( const ::testing::TestPartResult& result ) override
    {
        if ( result.failed() )
            std::fprintf( stderr, "[rank %d] %s:%d: %s\n", _rank, result.file_name() ? result.file_name() : "?",
                          result.line_number(), result.summary() );
    }

  private:
    int _rank;
};

} // namespace

int main( int argc, char* argv[] )
{
    MPI_Init( &argc, &argv );
    int rank = 0;
    MPI_Comm_rank( MPI_COMM_WORLD, &rank );
    Kokkos::initialize( argc, argv );
    ::testing::InitGoogleTest( &argc, argv );
    if ( rank != 0 )
    {
        auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
        delete listeners.Release( listeners.default_result_printer() );
        listeners.Append( new RankFailures( rank ) );
    }
    int result = RUN_ALL_TESTS();
    MPI_Allreduce( MPI_IN_PLACE, &result, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD );
    Kokkos::finalize();
    MPI_Finalize();
    return result;
}
