// The case reader on its own (no Kokkos needed): shortest round-trip numbers, the particle count from the
// geometry against the particles generated, the memory check, and the malformed-case corpus through `kmps run`.
#include <kmps/io/Case.hpp>
#include <kmps/io/Format.hpp>
#include <kmps/Geometry.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <algorithm>
#include <limits>
#include <regex>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace
{

const std::string cases = KMPS_CASES_DIR;

} // namespace

TEST( CaseFormat, ShortestRoundTrip )
{
    EXPECT_EQ( kmps::shortest( 1.0e-6 ), "1e-06" );
    EXPECT_EQ( kmps::shortest( 0.1 ), "0.1" );
    EXPECT_EQ( kmps::shortest( 1.0e300 ), "1e+300" );
    EXPECT_EQ( kmps::shortest( 5.0e-324 ), "5e-324" );
    EXPECT_EQ( kmps::shortest( 0.012 ), "0.012" );
    EXPECT_EQ( kmps::shortest( -9.81 ), "-9.81" );
    EXPECT_EQ( kmps::shortest( 1000.0 ), "1000" );
    EXPECT_EQ( kmps::shortest( 0.1 + 0.2 ), "0.30000000000000004" ); // not 0.3: it must read back the same
    for ( const double v : { 1.0e-6, 0.1, 1.0 / 3.0, 5.0e-324, 1.7976931348623157e308, 0.012 * 0.012 } )
        EXPECT_EQ( std::strtod( kmps::shortest( v ).c_str(), nullptr ), v ) << kmps::shortest( v );
    EXPECT_EQ( kmps::withUnit( 1.0e-3, "s" ), "0.001 s" );
}

TEST( CaseFormat, ResolvedCaseHasShortestNumbers )
{
    const auto c = kmps::readCase( cases + "/dam_break_2d.toml" );
    const std::string toml = kmps::resolvedCaseToml( c );
    EXPECT_NE( toml.find( "spacing = '0.012 m'" ), std::string::npos ) << toml;
    EXPECT_NE( toml.find( "'1e-06 m^2/s'" ), std::string::npos ) << toml;
    EXPECT_NE( toml.find( "'-9.81 m/s^2'" ), std::string::npos ) << toml;
    EXPECT_NE( toml.find( "surface_threshold = 0.97" ), std::string::npos ) << toml;
    EXPECT_EQ( toml.find( "0000000" ), std::string::npos ) << toml; // no %.17g tails
    // ... and it reads back to the same case, whose resolved text is the same.
    EXPECT_EQ( kmps::resolvedCaseToml( kmps::readCaseText( toml, "resolved" ) ), toml );
}

// A coarse case without probes: the default wall probe, 5 l0 up, would lie above a 3 m tank at l0 = 0.81 m, and the
// resolved case (which lists the probes) would then be refused (found by the fuzzer).
TEST( CaseFormat, DefaultProbesStayInsideTheTank )
{
    std::ifstream in( cases + "/dam_break_2d_20k.toml" );
    std::stringstream text;
    text << in.rdbuf();
    const std::string coarse = std::regex_replace( text.str(), std::regex( "spacing = \"0.01 m\"" ),
                                                   "spacing = \"0.81 m\"" );
    ASSERT_NE( coarse, text.str() );
    const auto c = kmps::readCaseText( coarse, "coarse.toml" );
    ASSERT_EQ( c.probes.size(), 2u );
    EXPECT_EQ( c.probes[1].name, "wall" );
    EXPECT_EQ( c.probes[1].position[1], 3.0 ); // the tank's top, not 5 l0 = 4.05 m
    const std::string toml = kmps::resolvedCaseToml( c );
    EXPECT_EQ( kmps::resolvedCaseToml( kmps::readCaseText( toml, "resolved" ) ), toml );
    // At the case's own spacing the wall probe keeps 5 l0.
    EXPECT_DOUBLE_EQ( kmps::readCaseText( text.str(), "fine.toml" ).probes[1].position[1], 0.05 );
}

// The count readCase refuses by is the count generateParticles lays out.
TEST( CaseFootprint, CountsMatchTheGeneratedParticles )
{
    std::vector<std::pair<std::string, std::vector<std::string>>> variants;
    for ( const auto& entry : fs::directory_iterator( cases ) )
        variants.push_back( { entry.path().string(), {} } );
    const std::string d2 = cases + "/dam_break_2d.toml";
    // Blocks off the lattice, overlapping blocks, a block touching lattice centres exactly, more wall layers.
    variants.push_back( { d2, { "water=[{min=['0.005 m','0.001 m'],max=['0.3 m','0.5 m']},"
                                "{min=['0.2 m','0.3 m'],max=['0.9 m','0.61 m']}]" } } );
    variants.push_back( { d2, { "water=[{min=['0.006 m','0.006 m'],max=['0.042 m','0.03 m']}]" } } );
    variants.push_back( { d2, { "tank.wall_layers=2", "tank.dummy_layers=5", "tank.size=['0.3 m','0.2 m']",
                                "water=[{min=['0 m','0 m'],max=['0.3 m','0.1 m']}]", "output.probe=[]" } } );
    for ( const auto& [path, sets] : variants )
    {
        const auto c = kmps::readCase( path, sets );
        const auto f = kmps::footprint( c );
        const auto h = kmps::generateParticles( c );
        double fluid = 0, wall = 0, dummy = 0;
        for ( const int t : h.type )
            ( t == kmps::Fluid ? fluid : t == kmps::Wall ? wall : dummy ) += 1;
        EXPECT_EQ( f.particles, double( h.size() ) ) << path;
        EXPECT_EQ( f.fluid, fluid ) << path;
        EXPECT_EQ( f.wall, wall ) << path;
        EXPECT_EQ( f.dummy, dummy ) << path;
    }
}

TEST( CaseFootprint, MemoryCheckNamesCountAndEstimate )
{
    const auto c = kmps::readCase( cases + "/dam_break_3d.toml" );
    const auto f = kmps::footprint( c );
    EXPECT_EQ( f.particles, 89168.0 );
    // Against `kmps bench`'s solver arrays for this case (149.4 MiB): the estimate is conservative, not wild.
    EXPECT_GT( f.solver_bytes, 149.4 * 1048576.0 );
    EXPECT_LT( f.solver_bytes, 2.0 * 149.4 * 1048576.0 );
    EXPECT_EQ( kmps::checkMemory( c, false, 1.0e12 ), "" );
    EXPECT_EQ( kmps::checkMemory( c, false, 0.0 ), "" ) << "unknown memory: not checked";
    const std::string host = kmps::checkMemory( c, false, 64.0 * 1048576.0 );
    EXPECT_TRUE( std::regex_search( host, std::regex( "key 'particles.spacing': 0.018 m gives 89168 particles "
                                                      "\\(25920 fluid, 63248 wall and dummy\\), about [0-9.]+ MiB of "
                                                      "host memory .* 64 MiB is available" ) ) )
        << host;
    const std::string device = kmps::checkMemory( c, true, 1.0e12, 64.0 * 1048576.0 );
    EXPECT_NE( device.find( "of device memory" ), std::string::npos ) << device;
    EXPECT_EQ( kmps::checkMemory( c, true, 1.0e12, 0.0 ), "" ) << "device memory unknown: not checked";
}

// The malformed-case corpus (tests/data/malformed/*.toml): each file's first line is `# expect: REGEX`, the
// message it must produce. Through the real program: exit code 2, the message, and no output directory.
namespace
{

struct Result
{
    int code;
    std::string output;
};

Result run( const std::string& args )
{
    const std::string cmd = std::string( KMPS_EXE ) + " " + args + " 2>&1";
    std::FILE* pipe = popen( cmd.c_str(), "r" );
    std::string out;
    char buf[4096];
    while ( std::fgets( buf, sizeof buf, pipe ) )
        out += buf;
    const int status = pclose( pipe );
    return { WIFEXITED( status ) ? WEXITSTATUS( status ) : -1, out };
}

std::vector<fs::path> corpus()
{
    std::vector<fs::path> files;
    for ( const auto& entry : fs::directory_iterator( KMPS_MALFORMED_DIR ) )
        if ( entry.path().extension() == ".toml" )
            files.push_back( entry.path() );
    std::sort( files.begin(), files.end() );
    return files;
}

std::string expectation( const fs::path& file )
{
    std::ifstream in( file, std::ios::binary );
    std::string first;
    std::getline( in, first );
    const std::string tag = "# expect: ";
    return first.rfind( tag, 0 ) == 0 ? first.substr( tag.size() ) : "";
}

} // namespace

TEST( CaseCorpus, AtLeastThirtyFilesEachWithItsMessage )
{
    const auto files = corpus();
    EXPECT_GE( files.size(), 30u );
    for ( const auto& f : files )
        EXPECT_FALSE( expectation( f ).empty() ) << f << ": first line must be '# expect: REGEX'";
}

TEST( CaseCorpus, ReaderRefusesEachWithItsMessage )
{
    for ( const auto& f : corpus() )
    {
        const std::regex expect( expectation( f ) );
        try
        {
            kmps::readCase( f.string() );
            ADD_FAILURE() << f << " was accepted";
        }
        catch ( const kmps::CaseError& e )
        {
            EXPECT_TRUE( std::regex_search( e.what(), expect ) ) << f << ": expected /" << expectation( f )
                                                                 << "/ in:\n" << e.what();
        }
    }
}

TEST( CaseCorpus, KmpsRunRefusesEachWithExitCode2AndWritesNothing )
{
    const fs::path dir = fs::temp_directory_path() / "kmps_case_corpus";
    fs::remove_all( dir );
    fs::create_directories( dir );
    for ( const auto& f : corpus() )
    {
        const fs::path out = dir / f.stem();
        const Result r = run( "run " + f.string() + " --output-dir " + out.string() );
        EXPECT_EQ( r.code, 2 ) << f << "\n" << r.output;
        EXPECT_TRUE( std::regex_search( r.output, std::regex( "^kmps: .*" + expectation( f ) ) ) )
            << f << ": expected /" << expectation( f ) << "/ in:\n" << r.output;
        EXPECT_FALSE( fs::exists( out ) ) << f << ": nothing may be written on bad input";
    }
    fs::remove_all( dir );
}

// Inputs that are no case file at all, made here rather than stored: a directory, a file of 1.1 MB.
TEST( CaseCorpus, DirectoryAndHugeFileAreRefused )
{
    const fs::path dir = fs::temp_directory_path() / "kmps_case_files";
    fs::remove_all( dir );
    fs::create_directories( dir / "case.toml" );
    Result r = run( "run " + ( dir / "case.toml" ).string() + " --output-dir " + ( dir / "out" ).string() );
    EXPECT_EQ( r.code, 2 ) << r.output;
    EXPECT_NE( r.output.find( "case.toml' is a directory, not a TOML file" ), std::string::npos ) << r.output;
    {
        std::ofstream huge( dir / "huge.toml" );
        for ( int i = 0; i < 110000; ++i )
            huge << "# padding\n";
    }
    r = run( "run " + ( dir / "huge.toml" ).string() + " --output-dir " + ( dir / "out" ).string() );
    EXPECT_EQ( r.code, 2 ) << r.output;
    EXPECT_NE( r.output.find( "is 1100000 bytes; a case file is a few kilobytes" ), std::string::npos ) << r.output;
    EXPECT_FALSE( fs::exists( dir / "out" ) );
    fs::remove_all( dir );
}

// Every case shipped in cases/ still passes, at its memory on this machine included.
TEST( CaseCorpus, ShippedCasesPass )
{
    for ( const auto& entry : fs::directory_iterator( cases ) )
    {
        const auto c = kmps::readCase( entry.path().string() );
        EXPECT_EQ( kmps::checkMemory( c, false, 64.0 * 1024 * 1048576.0 ), "" ) << entry.path();
    }
}

// method.preset: "paper" is the case as written; "stabilised" moves the defaults of the pressure radius and the
// shifting; a key given beside the preset wins; an unknown preset, gradient or shifting is refused by key.
TEST( CasePreset, PaperStabilisedAndOverrides )
{
    const std::string path = cases + "/dam_break_2d.toml";
    const auto paper = kmps::readCase( path );
    EXPECT_EQ( paper.preset, "paper" );
    EXPECT_EQ( paper.pressure_radius, 2.0 );
    EXPECT_EQ( paper.shifting, 0.0 );
    EXPECT_EQ( paper.gradient, kmps::GradientKind::Standard );
    const auto stabilised = kmps::readCase( path, { "method.preset=stabilised" } );
    EXPECT_EQ( stabilised.pressure_radius, 2.5 );
    EXPECT_EQ( stabilised.shifting, 0.03 );
    EXPECT_EQ( stabilised.beta, paper.beta );
    // The shifting's radius is the pressure radius unless given.
    EXPECT_EQ( paper.shifting_radius, 2.0 );
    EXPECT_EQ( stabilised.shifting_radius, 2.5 );
    EXPECT_EQ( kmps::readCase( path, { "method.preset=stabilised", "method.shifting_radius=2" } ).shifting_radius, 2.0 );
    const auto mixed = kmps::readCase(
        path, { "method.preset=stabilised", "method.pressure_radius=2.1", "method.gradient=corrected",
                "method.repulsion=all", "method.wall_surface_distance=1.2", "method.surface_density_term=false",
                "method.wall_clearance=0.25", "method.laplacian=hydrostatic", "method.repulsion_reference=hydrostatic",
                "method.surface_pressure=hydrostatic", "method.source_density=compatible" } );
    EXPECT_EQ( mixed.pressure_radius, 2.1 );
    EXPECT_EQ( mixed.shifting_radius, 2.1 );
    EXPECT_FALSE( mixed.shifting_surface_tangential );
    EXPECT_TRUE( kmps::readCase( path, { "method.shifting_surface=tangential" } ).shifting_surface_tangential );
    EXPECT_TRUE( mixed.repulsion_from_all );
    EXPECT_TRUE( mixed.laplacian_hydrostatic );
    EXPECT_TRUE( mixed.repulsion_hydrostatic );
    EXPECT_FALSE( stabilised.laplacian_hydrostatic );
    EXPECT_FALSE( stabilised.repulsion_hydrostatic );
    EXPECT_TRUE( mixed.surface_pressure_hydrostatic );
    EXPECT_FALSE( stabilised.surface_pressure_hydrostatic );
    EXPECT_TRUE( mixed.source_density_compatible );
    EXPECT_FALSE( stabilised.source_density_compatible );
    // The still-water preset: the stabilised one with the options that keep a tank at rest (on a case that does
    // not set beta_s itself: the dam break's file gives the paper's 0.97, which wins over the preset).
    const std::string still_path = cases + "/still_water_2d.toml";
    const auto still = kmps::readCase( still_path, { "method.preset=still_water" } );
    EXPECT_EQ( kmps::readCase( path, { "method.preset=still_water" } ).surface_threshold, 0.97 );
    EXPECT_EQ( still.pressure_radius, 2.5 );
    EXPECT_EQ( still.shifting, 0.03 );
    EXPECT_EQ( still.shifting_radius, 2.0 );
    EXPECT_FALSE( still.shifting_surface_tangential );
    EXPECT_EQ( still.surface_threshold, 0.9 );
    EXPECT_EQ( still.gradient, kmps::GradientKind::Corrected );
    EXPECT_TRUE( still.repulsion_from_all );
    EXPECT_TRUE( still.laplacian_hydrostatic );
    EXPECT_TRUE( still.repulsion_hydrostatic );
    EXPECT_TRUE( still.surface_pressure_hydrostatic );
    EXPECT_TRUE( still.source_density_compatible );
    EXPECT_EQ( still.wall_surface_distance, 0.0 );
    EXPECT_FALSE( still.surface_density_term );
    EXPECT_FALSE( still.gravity_in_source );
    EXPECT_TRUE( still.dry_wall_hydrostatic );
    // Its choices that need another key follow that key where a case changes it, rather than refuse the case.
    const auto standard_laplacian = kmps::readCase( still_path, { "method.preset=still_water", "method.laplacian=standard" } );
    EXPECT_TRUE( standard_laplacian.gravity_in_source );
    EXPECT_FALSE( standard_laplacian.dry_wall_hydrostatic );
    const auto zero_surface = kmps::readCase( still_path, { "method.preset=still_water", "method.surface_pressure=zero" } );
    EXPECT_FALSE( zero_surface.gravity_in_source );
    EXPECT_FALSE( zero_surface.dry_wall_hydrostatic );
    EXPECT_TRUE( kmps::readCase( still_path, { "method.preset=still_water", "method.source=standard" } ).surface_density_term );
    // The mixed source (not in the paper) has the density term too: the preset leaves it out of the surface rows.
    const auto mixed_source = kmps::readCase( still_path, { "method.preset=still_water", "method.source=mixed" } );
    EXPECT_EQ( mixed_source.source, kmps::SourceKind::Mixed );
    EXPECT_FALSE( mixed_source.surface_density_term );
    EXPECT_EQ( kmps::readCaseText( kmps::resolvedCaseToml( mixed_source ), "resolved" ).source, kmps::SourceKind::Mixed );
    EXPECT_EQ( still.beta, stabilised.beta );
    // Since the twenty-sixth landing the preset takes the water's reference density (not in the paper), and puts an
    // alpha that a case sets on the fluid's rows; each reads back through the resolved case, and a case may set the
    // reference back.
    EXPECT_TRUE( still.source_reference_water );
    EXPECT_EQ( still.compressibility, 0.0 );
    EXPECT_FALSE( still.compressibility_walls );
    const auto still_back = kmps::readCaseText( kmps::resolvedCaseToml( still ), "resolved" );
    EXPECT_TRUE( still_back.source_reference_water );
    EXPECT_FALSE( still_back.compressibility_walls );
    const auto lattice = kmps::readCase( still_path, { "method.preset=still_water", "method.source_reference=lattice" } );
    EXPECT_FALSE( lattice.source_reference_water );
    // Outside the preset: the lattice's reference, no alpha, alpha on every row where it is set.
    const auto paper_case = kmps::readCase( still_path, { "method.preset=paper" } );
    EXPECT_FALSE( paper_case.source_reference_water );
    EXPECT_EQ( paper_case.compressibility, 0.0 );
    EXPECT_TRUE( paper_case.compressibility_walls );
    const auto water = kmps::readCase( still_path, { "method.preset=stabilised", "method.source_density=compatible",
                                                     "method.source_reference=water" } );
    EXPECT_TRUE( water.source_reference_water );
    EXPECT_TRUE( kmps::readCaseText( kmps::resolvedCaseToml( water ), "resolved" ).source_reference_water );
    EXPECT_TRUE( water.compressibility_walls );
    const auto fluid_alpha = kmps::readCase( still_path, { "method.compressibility=\"1e-7 1/Pa\"",
                                                            "method.compressibility_walls=false" } );
    EXPECT_FALSE( fluid_alpha.compressibility_walls );
    EXPECT_FALSE( kmps::readCaseText( kmps::resolvedCaseToml( fluid_alpha ), "resolved" ).compressibility_walls );
    // With the standard source density the preset falls back to the lattice's reference (which "water" needs).
    const auto standard_density =
        kmps::readCase( still_path, { "method.preset=still_water", "method.source_density=standard" } );
    EXPECT_FALSE( standard_density.source_density_compatible );
    EXPECT_FALSE( standard_density.source_reference_water );
    const std::string still_toml = kmps::resolvedCaseToml( still );
    EXPECT_EQ( kmps::resolvedCaseToml( kmps::readCaseText( still_toml, "resolved" ) ), still_toml );
    // The turbulence model is in no preset; its constant reads back through the resolved case.
    EXPECT_FALSE( still.turbulence_sps );
    const auto sps = kmps::readCase( path, { "method.turbulence=sps", "method.smagorinsky=0.17" } );
    EXPECT_TRUE( sps.turbulence_sps );
    EXPECT_EQ( sps.smagorinsky, 0.17 );
    const auto sps_back = kmps::readCaseText( kmps::resolvedCaseToml( sps ), "resolved" );
    EXPECT_TRUE( sps_back.turbulence_sps );
    EXPECT_EQ( sps_back.smagorinsky, 0.17 );
    EXPECT_EQ( mixed.wall_surface_distance, 1.2 );
    EXPECT_FALSE( mixed.surface_density_term );
    EXPECT_EQ( mixed.wall_clearance, 0.25 );
    EXPECT_EQ( stabilised.wall_clearance, 0.0 );
    EXPECT_FALSE( stabilised.repulsion_from_all );
    EXPECT_EQ( stabilised.wall_surface_distance, 0.0 );
    EXPECT_TRUE( stabilised.surface_density_term );
    EXPECT_EQ( mixed.shifting, 0.03 );
    EXPECT_EQ( mixed.gradient, kmps::GradientKind::Corrected );
    // The resolved case reads back to the same case.
    const std::string toml = kmps::resolvedCaseToml( mixed );
    EXPECT_EQ( kmps::resolvedCaseToml( kmps::readCaseText( toml, "resolved" ) ), toml );
    for ( const auto& [set, expect] : { std::pair{ "method.preset=fast", "unknown preset 'fast'" },
                                        std::pair{ "method.gradient=smooth", "unknown gradient 'smooth'" },
                                        std::pair{ "method.shifting=1.5", "method.shifting" },
                                        std::pair{ "method.shifting_radius=3", "between 1 and method.pressure_radius" },
                                        std::pair{ "method.shifting_surface=normal", "unknown choice 'normal'" },
                                        std::pair{ "method.repulsion=strong", "unknown repulsion 'strong'" },
                                        std::pair{ "method.repulsion=all", "needs method.gradient = \"corrected\"" },
                                        std::pair{ "method.repulsion_reference=hydrostatic", "needs method.gradient = \"corrected\"" },
                                        std::pair{ "method.repulsion_reference=lowest", "unknown reference 'lowest'" },
                                        std::pair{ "method.laplacian=corrected", "unknown Laplacian 'corrected'" },
                                        std::pair{ "method.surface_pressure=ambient", "unknown choice 'ambient'" },
                                        std::pair{ "method.source_density=smooth", "unknown choice 'smooth'" },
                                        std::pair{ "method.source_reference=mean", "unknown reference 'mean'" },
                                        std::pair{ "method.source_reference=water", "needs method.source_density" },
                                        std::pair{ "method.wall_surface_distance=2.5", "method.wall_surface_distance" },
                                        std::pair{ "method.surface_cover=-1", "method.surface_cover" },
                                        std::pair{ "method.wall_clearance=0.6", "must lie in [0, 0.5]" } } )
    {
        try
        {
            kmps::readCase( path, { set } );
            ADD_FAILURE() << set << " was accepted";
        }
        catch ( const kmps::CaseError& e )
        {
            EXPECT_NE( std::string( e.what() ).find( expect ), std::string::npos ) << e.what();
            EXPECT_NE( std::string( e.what() ).find( std::string( set ).substr( 0, std::string( set ).find( '=' ) ) ),
                       std::string::npos )
                << e.what();
        }
    }
    try
    {
        kmps::readCase( path, { "method.source=standard", "method.surface_density_term=false" } );
        ADD_FAILURE() << "surface_density_term = false with the standard source was accepted";
    }
    catch ( const kmps::CaseError& e )
    {
        EXPECT_NE( std::string( e.what() ).find( "method.surface_density_term" ), std::string::npos ) << e.what();
    }
}
