// The command line on bad input: one message naming the key, exit code 2, nothing written.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace
{

struct Result
{
    int code;
    std::string output;
};

// kmps ARGS, with the environment assignments `env` ("NAME=VALUE ...") in front.
Result run( const std::string& args, const std::string& env = "" )
{
    const std::string cmd = env + ( env.empty() ? "" : " " ) + std::string( KMPS_EXE ) + " " + args + " 2>&1";
    std::FILE* pipe = popen( cmd.c_str(), "r" );
    std::string out;
    char buf[4096];
    while ( std::fgets( buf, sizeof buf, pipe ) )
        out += buf;
    const int status = pclose( pipe );
    return { WIFEXITED( status ) ? WEXITSTATUS( status ) : -1, out };
}

std::string readFile( const std::string& path )
{
    std::ifstream in( path );
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

class Cli : public ::testing::Test
{
  protected:
    void SetUp() override
    {
        dir = fs::temp_directory_path() /
              ( std::string( "kmps_cli_" ) + ::testing::UnitTest::GetInstance()->current_test_info()->name() );
        fs::remove_all( dir );
        fs::create_directories( dir );
        base = readFile( std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml" );
    }
    void TearDown() override { fs::remove_all( dir ); }

    // Writes the dam-break case with `from` replaced by `to`, runs it, and checks code, message and that the
    // output directory was not created.
    void expectRefused( const std::string& from, const std::string& to, const std::string& message )
    {
        const auto at = base.find( from );
        ASSERT_NE( at, std::string::npos ) << from;
        std::string text = base;
        text.replace( at, from.size(), to );
        const std::string path = ( dir / "case.toml" ).string();
        std::ofstream( path ) << text;
        const auto out = dir / "out";
        const Result r = run( "run " + path + " --output-dir " + out.string() );
        EXPECT_EQ( r.code, 2 ) << r.output;
        EXPECT_TRUE( std::regex_search( r.output, std::regex( message ) ) ) << "expected /" << message << "/ in:\n"
                                                                           << r.output;
        EXPECT_FALSE( fs::exists( out ) ) << "nothing may be written on bad input";
    }

    fs::path dir;
    std::string base;
};

} // namespace

TEST_F( Cli, UnknownKey ) { expectRefused( "beta = 0.5", "beta = 0.5\nbetta = 0.5", "key 'method.betta': unknown key" ); }
TEST_F( Cli, MissingRequiredKey ) { expectRefused( "spacing = \"0.012 m\"", "", "key 'particles.spacing': missing" ); }
TEST_F( Cli, WrongUnit ) { expectRefused( "\"0.012 m\"", "\"0.012 kg\"", "particles.spacing.*unit 'kg' is not a length" ); }
TEST_F( Cli, MissingUnit ) { expectRefused( "\"0.012 m\"", "0.012", "particles.spacing.*missing unit" ); }
TEST_F( Cli, ZeroSpacing ) { expectRefused( "\"0.012 m\"", "\"0 m\"", "particles.spacing.*must be positive" ); }
TEST_F( Cli, NegativeTimeStep ) { expectRefused( "\"1.0e-3 s\"", "\"-1.0e-3 s\"", "time.dt_max.*must be positive" ); }
TEST_F( Cli, ZeroDensity ) { expectRefused( "\"1000 kg/m^3\"", "\"0 kg/m^3\"", "fluid.density.*must be positive" ); }
TEST_F( Cli, NegativeViscosity )
{
    expectRefused( "\"1.0e-6 m^2/s\"", "\"-1.0e-6 m^2/s\"", "fluid.viscosity.*must be positive" );
}
TEST_F( Cli, EmptyTank ) { expectRefused( "[\"1.62 m\", \"0.96 m\"]", "[\"0 m\", \"0.96 m\"]", "tank.size\\[0\\].*empty" ); }
TEST_F( Cli, InvertedBlock ) { expectRefused( "max = [\"0.324 m\"", "max = [\"-0.324 m\"", "water\\[0\\].max.*inverted" ); }
TEST_F( Cli, BlockOutsideTank )
{
    expectRefused( "max = [\"0.324 m\", \"0.648 m\"]", "max = [\"0.324 m\", \"1.648 m\"]", "water\\[0\\].*outside the tank" );
}
TEST_F( Cli, UnknownWeight ) { expectRefused( "\"log\"", "\"gaussian\"", "method.weight.*unknown weight 'gaussian'" ); }
TEST_F( Cli, UnknownSource ) { expectRefused( "\"improved\"", "\"better\"", "method.source.*unknown source 'better'" ); }
TEST_F( Cli, TomlSyntaxNamesTheLine ) { expectRefused( "dimension = 2", "dimension = = 2", "case.toml:4:[0-9]+: " ); }

TEST_F( Cli, SetOverrideIsValidatedToo )
{
    const Result r = run( "run " + std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml --set method.weight=cubic " +
                          "--output-dir " + ( dir / "out" ).string() );
    EXPECT_EQ( r.code, 2 );
    EXPECT_NE( r.output.find( "unknown weight 'cubic'" ), std::string::npos ) << r.output;
    EXPECT_FALSE( fs::exists( dir / "out" ) );
}

// Started by an MPI launcher as several ranks (the variables Open MPI's mpirun and Hydra set in every rank):
// refused before anything is written; one rank is a normal run.
TEST_F( Cli, SeveralMpiRanksAreRefused )
{
    const std::string case_file = std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml";
    for ( const std::string variable : { "OMPI_COMM_WORLD_SIZE", "PMI_SIZE" } )
        for ( const std::string command : { "run", "bench" } )
        {
            const Result r = run( command + " " + case_file +
                                      ( command == "run" ? " --output-dir " + ( dir / "out" ).string() : "" ),
                                  variable + "=4" );
            EXPECT_EQ( r.code, 2 ) << r.output;
            EXPECT_NE( r.output.find( command + ": started as 4 MPI ranks (" + variable + "=4)" ), std::string::npos )
                << r.output;
            EXPECT_FALSE( fs::exists( dir / "out" ) );
        }
    const Result one =
        run( "run " + case_file + " --steps 2 --output-dir " + ( dir / "one" ).string(), "OMPI_COMM_WORLD_SIZE=1" );
    EXPECT_EQ( one.code, 0 ) << one.output;
    EXPECT_TRUE( fs::exists( dir / "one" / "steps.csv" ) );
}

// The 2D dam break with no headroom above its 0.96 m tank: the run-up on the far wall throws particles over the top
// from t = 0.68 s. By default they are removed, reported, counted in steps.csv, and the run (and a restart from its
// checkpoint, which has fewer particles than the case makes) goes on; with tank.on_escape = "stop" it is a
// blow-up (exit 3).
TEST_F( Cli, ParticlesThatLeaveTheDomainAreRemoved )
{
    const std::string case_file = std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml";
    const std::string sets = " --set tank.headroom='\"0 m\"' --set time.end='\"0.69 s\"'";
    const Result r = run( "run " + case_file + sets + " --output-dir " + ( dir / "run" ).string() );
    ASSERT_EQ( r.code, 0 ) << r.output;
    EXPECT_TRUE( std::regex_search( r.output, std::regex( "fluid particles left the domain \\(ids [0-9]+.*removed" ) ) )
        << r.output;
    std::istringstream steps( readFile( ( dir / "run" / "steps.csv" ).string() ) );
    std::string line;
    std::getline( steps, line );
    ASSERT_EQ( line.substr( line.rfind( ',' ) + 1 ), "escaped" );
    long escaped = 0;
    while ( std::getline( steps, line ) )
        escaped += std::stol( line.substr( line.rfind( ',' ) + 1 ) );
    EXPECT_GT( escaped, 0 );
    EXPECT_NE( r.output.find( std::to_string( escaped ) + " fluid particles left the domain and were removed" ),
               std::string::npos )
        << r.output;

    const Result more = run( "run --restart " + ( dir / "run" ).string() + " --set time.end='\"0.695 s\"'" );
    EXPECT_EQ( more.code, 0 ) << more.output;

    const Result stop =
        run( "run " + case_file + sets + " --set tank.on_escape=stop --output-dir " + ( dir / "stop" ).string() );
    EXPECT_EQ( stop.code, 3 ) << stop.output;
    EXPECT_NE( stop.output.find( "left the domain" ), std::string::npos ) << stop.output;
}

TEST_F( Cli, EarlierRunIsNotOverwritten )
{
    const auto out = dir / "out";
    fs::create_directories( out );
    std::ofstream( out / "case.resolved.toml" ) << "# an earlier run\n";
    const Result r =
        run( "run " + std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml --output-dir " + out.string() );
    EXPECT_EQ( r.code, 2 );
    EXPECT_NE( r.output.find( "holds an earlier run" ), std::string::npos ) << r.output;
    EXPECT_EQ( readFile( ( out / "case.resolved.toml" ).string() ), "# an earlier run\n" );
}

TEST_F( Cli, BackendNotCompiledInSaysHowToEnableIt )
{
#ifdef KOKKOS_ENABLE_CUDA
    GTEST_SKIP() << "this build has CUDA";
#else
    const Result r = run( "run " + std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml --backend cuda --output-dir " +
                          ( dir / "out" ).string() );
    EXPECT_EQ( r.code, 2 );
    EXPECT_NE( r.output.find( "Kokkos_ENABLE_CUDA=ON" ), std::string::npos ) << r.output;
    EXPECT_FALSE( fs::exists( dir / "out" ) );
#endif
}

TEST_F( Cli, ShortRunWritesEverything )
{
    const auto out = dir / "out";
    const Result r = run( "run " + std::string( KMPS_CASES_DIR ) +
                          "/dam_break_2d.toml --set time.max_steps=5 --output-dir " + out.string() );
    ASSERT_EQ( r.code, 0 ) << r.output;
    EXPECT_NE( r.output.find( "kmps 0." ), std::string::npos ) << "banner";
    EXPECT_NE( r.output.find( "Kokkos' configuration in " ), std::string::npos ) << "banner";
    for ( const char* f : { "case.resolved.toml", "kmps.xdmf", "steps.csv", "front.csv", "probes.csv",
                            "kokkos_configuration.txt", "frames/frame_00000.h5", "frames/frame_00001.h5" } )
        EXPECT_TRUE( fs::exists( out / f ) ) << f;
    // The resolved case is a valid case that reproduces the run's values.
    const Result again = run( "run " + ( out / "case.resolved.toml" ).string() + " --set time.max_steps=1 --output-dir " +
                              ( dir / "again" ).string() );
    EXPECT_EQ( again.code, 0 ) << again.output;
    EXPECT_EQ( readFile( ( dir / "again" / "case.resolved.toml" ).string() ),
               readFile( ( out / "case.resolved.toml" ).string() ).replace(
                   readFile( ( out / "case.resolved.toml" ).string() ).find( "max_steps = 5" ), 13, "max_steps = 1" ) );
}

TEST_F( Cli, CompareMatchesByIdAndGatesOnTolerance )
{
    const std::string c = std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml";
    ASSERT_EQ( run( "run " + c + " --set time.max_steps=3 --output-dir " + ( dir / "a" ).string() ).code, 0 );
    ASSERT_EQ( run( "run " + c + " --set time.max_steps=4 --output-dir " + ( dir / "b" ).string() ).code, 0 );
    const Result same = run( "compare " + ( dir / "a" ).string() + " " + ( dir / "a" / "frames" / "frame_00001.h5" ).string() );
    EXPECT_EQ( same.code, 0 ) << same.output;
    EXPECT_NE( same.output.find( "largest relative difference 0.000000e+00" ), std::string::npos ) << same.output;
    const Result differ = run( "compare " + ( dir / "a" ).string() + " " + ( dir / "b" ).string() + " --tolerance 1e-12" );
    EXPECT_EQ( differ.code, 1 ) << differ.output;
    EXPECT_NE( differ.output.find( "2670 particles matched by id" ), std::string::npos ) << differ.output;
    const Result loose = run( "compare " + ( dir / "a" ).string() + " " + ( dir / "b" ).string() + " --tolerance 1" );
    EXPECT_EQ( loose.code, 0 ) << loose.output;
    const Result missing = run( "compare " + ( dir / "a" ).string() + " " + ( dir / "nothing" ).string() );
    EXPECT_EQ( missing.code, 2 ) << missing.output;
}

// kmps bench and the new solver keys on bad input: one message, exit code 2.
TEST_F( Cli, BenchRefusesBadInput )
{
    const std::string c = std::string( KMPS_CASES_DIR ) + "/dam_break_2d.toml";
    struct Bad
    {
        std::string args, message;
    };
    for ( const Bad& bad : { Bad{ "--json " + ( dir / "no" / "such" / "x.json" ).string(), "--json: directory" },
                             Bad{ "--steps 0", "--steps: '0' is not a positive integer" },
                             Bad{ "--repeat x", "--repeat: 'x' is not a positive integer" },
                             Bad{ "--warmup -1", "--warmup: '-1' is not a non-negative integer" },
                             Bad{ "--overwrite", "unknown option '--overwrite'" },
                             Bad{ "--set solver.kernels=fast", "key 'solver.kernels': unknown kernels 'fast'" },
                             Bad{ "--set solver.method=ilu", "key 'solver.method': unknown method 'ilu'" },
                             Bad{ "--set method.neighbor_skin=-1", "key 'method.neighbor_skin': must be between" } } )
    {
        const Result r = run( "bench " + c + " " + bad.args );
        EXPECT_EQ( r.code, 2 ) << bad.args << "\n" << r.output;
        EXPECT_NE( r.output.find( bad.message ), std::string::npos ) << bad.args << "\n" << r.output;
    }
}
