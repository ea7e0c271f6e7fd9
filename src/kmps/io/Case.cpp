#include <kmps/io/Case.hpp>
#include <kmps/io/Format.hpp>

#include <toml++/toml.h>

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

namespace kmps
{
namespace
{

// Units each kind of quantity accepts, with their factor to SI.
using UnitTable = std::map<std::string, double>;
const UnitTable length_units{ { "m", 1.0 }, { "cm", 1.0e-2 }, { "mm", 1.0e-3 } };
const UnitTable time_units{ { "s", 1.0 }, { "ms", 1.0e-3 } };
const UnitTable density_units{ { "kg/m^3", 1.0 }, { "g/cm^3", 1.0e3 } };
const UnitTable viscosity_units{ { "m^2/s", 1.0 }, { "mm^2/s", 1.0e-6 }, { "cSt", 1.0e-6 } };
const UnitTable acceleration_units{ { "m/s^2", 1.0 } };
const UnitTable compressibility_units{ { "1/Pa", 1.0 } };

std::string unitList( const UnitTable& units )
{
    std::string s;
    for ( const auto& [name, factor] : units )
        s += ( s.empty() ? "" : ", " ) + name;
    return s;
}

// Reads typed values out of the TOML tree, remembers which keys it consumed (so that anything left over is
// reported as unknown) and collects every problem instead of stopping at the first.
class Reader
{
  public:
    Reader( toml::table& root, std::string file )
        : _root( root )
        , _file( std::move( file ) )
    {
    }

    void error( const std::string& key, const std::string& what )
    {
        _errors.push_back( _file + ": key '" + key + "': " + what );
    }

    const std::vector<std::string>& errors() const { return _errors; }

    toml::node* find( const std::string& key )
    {
        _used.insert( key );
        toml::node* node = &_root;
        std::stringstream ss( key );
        std::string part;
        while ( std::getline( ss, part, '.' ) )
        {
            const auto bracket = part.find( '[' );
            std::string name = part.substr( 0, bracket );
            auto* table = node->as_table();
            if ( !table )
                return nullptr;
            node = table->get( name );
            if ( !node )
                return nullptr;
            if ( bracket != std::string::npos )
            {
                const auto index = std::stoul( part.substr( bracket + 1 ) );
                auto* array = node->as_array();
                if ( !array || index >= array->size() )
                    return nullptr;
                node = array->get( index );
            }
        }
        return node;
    }

    bool has( const std::string& key )
    {
        const bool was_used = _used.count( key ) > 0;
        const bool found = find( key ) != nullptr;
        if ( !was_used )
            _used.erase( key );
        return found;
    }

    std::size_t arraySize( const std::string& key )
    {
        const bool was_used = _used.count( key ) > 0;
        auto* node = find( key );
        if ( !node )
        {
            if ( !was_used )
                _used.erase( key );
            return 0;
        }
        if ( auto* array = node->as_array(); array && array->empty() )
            return 0; // read: an empty array is no unknown key (the caller says whether it may be empty)
        if ( !was_used )
            _used.erase( key );
        if ( auto* array = node->as_array(); array && array->is_array_of_tables() )
            return array->size();
        error( key, "must be an array of tables ([[" + key + "]])" );
        return 0;
    }

    // A dimensional value: a string "<number> <unit>".
    double quantity( const std::string& key, const UnitTable& units, const char* kind, std::optional<double> fallback )
    {
        auto* node = find( key );
        if ( !node )
        {
            if ( !fallback )
                error( key, std::string( "missing (required " ) + kind + ", e.g. \"1 " + units.begin()->first + "\")" );
            return fallback.value_or( 0.0 );
        }
        return parseQuantity( key, *node, units, kind );
    }

    double parseQuantity( const std::string& key, const toml::node& node, const UnitTable& units, const char* kind )
    {
        if ( node.is_number() )
        {
            error( key, std::string( "missing unit: write the " ) + kind + " as a string with a unit, e.g. \"" +
                            shortest( node.value<double>().value_or( 0.0 ) ) + " " + units.begin()->first +
                            "\" (units: " + unitList( units ) + ")" );
            return 0.0;
        }
        if ( !node.is_string() )
        {
            error( key, std::string( "must be a " ) + kind + " string such as \"1 " + units.begin()->first + "\"" );
            return 0.0;
        }
        const std::string text = *node.value<std::string>();
        // A decimal number (std::from_chars: no hexadecimal, no locale), then the unit.
        const char* begin = text.c_str() + std::min( text.find_first_not_of( ' ' ), text.size() );
        const char* const last = text.c_str() + text.size();
        if ( begin < last && *begin == '+' )
            ++begin;
        double value = 0.0;
        const auto [end, ec] = std::from_chars( begin, last, value, std::chars_format::general );
        if ( ec == std::errc::invalid_argument )
        {
            error( key, "'" + text + "' does not start with a number" );
            return 0.0;
        }
        if ( ec == std::errc::result_out_of_range )
        {
            error( key, "'" + text + "': the number is out of the range of a double" );
            return 0.0;
        }
        std::string unit( end, last );
        unit.erase( 0, unit.find_first_not_of( ' ' ) );
        unit.erase( unit.find_last_not_of( ' ' ) + 1 );
        if ( unit.empty() )
        {
            error( key, "'" + text + "' has no unit (" + kind + " units: " + unitList( units ) + ")" );
            return 0.0;
        }
        const auto it = units.find( unit );
        if ( it == units.end() )
        {
            error( key, "unit '" + unit + "' is not a " + kind + " unit (use " + unitList( units ) + ")" );
            return 0.0;
        }
        if ( !std::isfinite( value ) )
        {
            error( key, "'" + text + "' is not finite" );
            return 0.0;
        }
        return value * it->second;
    }

    Vec3 vector( const std::string& key, const int dim, const UnitTable& units, const char* kind,
                 std::optional<Vec3> fallback )
    {
        auto* node = find( key );
        if ( !node )
        {
            if ( !fallback )
                error( key, std::string( "missing (required array of " ) + std::to_string( dim ) + " " + kind +
                                "s)" );
            return fallback.value_or( Vec3{} );
        }
        auto* array = node->as_array();
        if ( !array || static_cast<int>( array->size() ) != dim )
        {
            error( key, std::string( "must be an array of " ) + std::to_string( dim ) + " " + kind +
                            "s, one per axis (dimension = " + std::to_string( dim ) + ")" );
            return Vec3{};
        }
        Vec3 v{ 0.0, 0.0, 0.0 };
        for ( int d = 0; d < dim; ++d )
            v[d] = parseQuantity( key + "[" + std::to_string( d ) + "]", *array->get( d ), units, kind );
        return v;
    }

    double number( const std::string& key, const double fallback )
    {
        auto* node = find( key );
        if ( !node )
            return fallback;
        if ( !node->is_number() )
        {
            error( key, "must be a number" );
            return fallback;
        }
        const double v = *node->value<double>();
        if ( !std::isfinite( v ) )
        {
            error( key, "must be a finite number (got " + shortest( v ) + ")" );
            return fallback;
        }
        return v;
    }

    int integer( const std::string& key, const int fallback )
    {
        auto* node = find( key );
        if ( !node )
            return fallback;
        if ( !node->is_integer() )
        {
            error( key, "must be an integer" );
            return fallback;
        }
        // A 64-bit TOML integer cast to int would wrap (dimension = 4294967298 read as 2).
        const int64_t v = *node->value<int64_t>();
        if ( v < INT_MIN || v > INT_MAX )
        {
            error( key, "integer " + std::to_string( v ) + " is out of range" );
            return fallback;
        }
        return static_cast<int>( v );
    }

    bool boolean( const std::string& key, const bool fallback )
    {
        auto* node = find( key );
        if ( !node )
            return fallback;
        if ( !node->is_boolean() )
        {
            error( key, "must be true or false" );
            return fallback;
        }
        return *node->value<bool>();
    }

    std::string string( const std::string& key, std::optional<std::string> fallback )
    {
        auto* node = find( key );
        if ( !node )
        {
            if ( !fallback )
                error( key, "missing (required string)" );
            return fallback.value_or( "" );
        }
        if ( !node->is_string() )
        {
            error( key, "must be a string" );
            return fallback.value_or( "" );
        }
        return *node->value<std::string>();
    }

    // Every key of the file that no read asked for is an error: a misspelt key must not be silently ignored.
    void reportUnknown() { walk( _root, "" ); }

  private:
    void walk( const toml::table& table, const std::string& prefix )
    {
        for ( const auto& [k, node] : table )
        {
            const std::string key = prefix + std::string( k.str() );
            if ( auto* sub = node.as_table() )
            {
                // An empty table has no key to report: name the table itself ([fluidd] alone).
                if ( sub->empty() && !_used.count( key ) && !usedUnder( key + "." ) )
                    error( key, "unknown table" );
                walk( *sub, key + "." );
            }
            else if ( auto* array = node.as_array(); array && array->is_array_of_tables() && !array->empty() )
            {
                for ( std::size_t i = 0; i < array->size(); ++i )
                    walk( *array->get( i )->as_table(), key + "[" + std::to_string( i ) + "]." );
            }
            else if ( !_used.count( key ) )
                error( key, "unknown key" );
        }
    }

    bool usedUnder( const std::string& prefix ) const
    {
        const auto it = _used.lower_bound( prefix );
        return it != _used.end() && it->compare( 0, prefix.size(), prefix ) == 0;
    }

    toml::table& _root;
    std::string _file;
    std::set<std::string> _used;
    std::vector<std::string> _errors;
};

// The lattice indices i in [0, inner) along one axis whose centres (i + 1/2) l0 lie strictly inside (lo, hi), as
// generateParticles (Geometry.cpp) tests them point by point: [first, last). Counted, not enumerated, so that a
// spacing of 1e-9 m is refused at once; the few steps at the ends reproduce its floating-point comparisons.
std::pair<double, double> latticeRange( const double lo, const double hi, const double l0, const double inner )
{
    auto centre = [&]( const double i ) { return ( i + 0.5 ) * l0; };
    double first = std::clamp( std::floor( lo / l0 - 0.5 ), 0.0, inner );
    double last = std::clamp( std::ceil( hi / l0 - 0.5 ), 0.0, inner );
    if ( inner < 0x1p52 ) // beyond, i + 1 == i: the count is only an estimate there, and refused anyway
        for ( int k = 0; k < 4; ++k )
        {
            if ( first > 0.0 && centre( first - 1.0 ) > lo )
                first -= 1.0;
            else if ( first < inner && !( centre( first ) > lo ) )
                first += 1.0;
            if ( last > 0.0 && !( centre( last - 1.0 ) < hi ) )
                last -= 1.0;
            else if ( last < inner && centre( last ) < hi )
                last += 1.0;
        }
    return { first, std::max( first, last ) };
}

// Lattice points q != 0 with |q| < radius (in spacings): the neighbours of a particle inside a full lattice.
double latticeNeighbours( const int dim, const double radius )
{
    const int m = static_cast<int>( std::ceil( std::clamp( radius, 0.0, 2.0 * max_radius ) ) );
    const int mz = dim == 3 ? m : 0;
    double count = 0.0;
    for ( int k = -mz; k <= mz; ++k )
        for ( int j = -m; j <= m; ++j )
            for ( int i = -m; i <= m; ++i )
            {
                const double q2 = double( i * i + j * j + k * k );
                count += q2 > 0.0 && q2 < radius * radius;
            }
    return count;
}

std::string bytesText( const double bytes )
{
    const char* units[] = { "B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB" };
    double v = bytes;
    int u = 0;
    while ( v >= 1024.0 && u < 6 )
    {
        v /= 1024.0;
        ++u;
    }
    char buf[64];
    std::snprintf( buf, sizeof buf, "%.3g %s", v, units[u] );
    return buf;
}

std::string countText( const double n )
{
    char buf[64];
    if ( n < 1.0e7 )
        std::snprintf( buf, sizeof buf, "%.0f", n );
    else
        std::snprintf( buf, sizeof buf, "%.3g", n );
    return buf;
}

void applyOverride( toml::table& root, const std::string& assignment )
{
    const auto eq = assignment.find( '=' );
    if ( eq == std::string::npos || eq == 0 )
        throw CaseError( "--set '" + assignment + "': expected key=value" );
    const std::string key = assignment.substr( 0, eq );
    const std::string text = assignment.substr( eq + 1 );
    toml::table parsed;
    try
    {
        parsed = toml::parse( "v = " + text );
    }
    catch ( const toml::parse_error& )
    {
        // Not a TOML value: take it as a bare string, so that --set method.weight=standard works.
        parsed = toml::table{ { "v", text } };
    }
    toml::table* table = &root;
    std::stringstream ss( key );
    std::string part;
    std::vector<std::string> parts;
    while ( std::getline( ss, part, '.' ) )
        parts.push_back( part );
    if ( parts.empty() || key.back() == '.' ||
         std::any_of( parts.begin(), parts.end(), []( const std::string& p ) { return p.empty(); } ) )
        throw CaseError( "--set '" + assignment + "': '" + key + "' is not a dotted key such as method.beta" );
    for ( std::size_t i = 0; i + 1 < parts.size(); ++i )
    {
        auto* next = table->get( parts[i] );
        if ( !next )
            next = table->insert( parts[i], toml::table{} ).first->second.as_table();
        if ( !next->is_table() )
            throw CaseError( "--set '" + assignment + "': '" + parts[i] + "' is not a table" );
        table = next->as_table();
    }
    table->insert_or_assign( parts.back(), *parsed.get( "v" ) );
}

// TOML text with every float in its shortest round-trip form (Debian's toml++ 3.3 is built without
// TOML_FLOAT_CHARCONV and prints 0.97 as 0.96999999999999997): values first, then tables, then arrays of tables.
void printValue( std::ostream& os, const toml::node& node )
{
    if ( auto* f = node.as_floating_point() )
    {
        const std::string text = shortest( f->get() );
        os << text << ( text.find_first_of( ".en" ) == std::string::npos ? ".0" : "" );
    }
    else if ( auto* a = node.as_array() )
    {
        os << "[ ";
        for ( std::size_t i = 0; i < a->size(); ++i )
        {
            os << ( i ? ", " : "" );
            printValue( os, *a->get( i ) );
        }
        os << " ]";
    }
    else
        node.visit( [&]( const auto& v ) { os << v; } );
}

void printToml( std::ostream& os, const toml::table& table, const std::string& prefix )
{
    auto isTables = []( const toml::node& n ) {
        return n.is_array() && !n.as_array()->empty() && n.as_array()->is_array_of_tables();
    };
    for ( const auto& [key, node] : table )
        if ( !node.is_table() && !isTables( node ) )
        {
            os << key.str() << " = ";
            printValue( os, node );
            os << "\n";
        }
    for ( const auto& [key, node] : table )
        if ( node.is_table() )
        {
            const std::string name = prefix + std::string( key.str() );
            os << "\n[" << name << "]\n";
            printToml( os, *node.as_table(), name + "." );
        }
    for ( const auto& [key, node] : table )
        if ( isTables( node ) )
        {
            const std::string name = prefix + std::string( key.str() );
            for ( const auto& element : *node.as_array() )
            {
                os << "\n[[" << name << "]]\n";
                printToml( os, *element.as_table(), name + "." );
            }
        }
}

} // namespace

const char* sourceName( const SourceKind kind )
{
    return kind == SourceKind::Standard ? "standard" : kind == SourceKind::Improved ? "improved" : "mixed";
}

const char* gradientName( const GradientKind kind )
{
    return kind == GradientKind::Standard ? "standard" : "corrected";
}

const char* cgKernelsName( const CGKernels kind )
{
    switch ( kind )
    {
    case CGKernels::Auto:
        return "auto";
    case CGKernels::SingleLaunch:
        return "single-launch";
    case CGKernels::ThreeKernel:
        return "three-kernel";
    case CGKernels::KokkosKernels:
        return "kokkos-kernels";
    }
    return "?";
}

Case readCase( const std::string& path, const std::vector<std::string>& overrides )
{
    namespace fs = std::filesystem;
    std::error_code ec;
    const auto status = fs::status( path, ec );
    if ( !fs::exists( status ) )
        throw CaseError( "case file '" + path + "' not found" );
    if ( fs::is_directory( status ) )
        throw CaseError( "case file '" + path + "' is a directory, not a TOML file" );
    if ( !fs::is_regular_file( status ) )
        throw CaseError( "case file '" + path + "' is not a regular file" );
    const auto size = fs::file_size( path, ec );
    if ( !ec && size > max_case_bytes )
        throw CaseError( "case file '" + path + "' is " + std::to_string( size ) + " bytes; a case file is a few " +
                         "kilobytes of TOML (at most " + std::to_string( max_case_bytes ) + " bytes)" );
    std::ifstream in( path, std::ios::binary );
    if ( !in )
        throw CaseError( "case file '" + path + "' cannot be read" );
    std::ostringstream text;
    text << in.rdbuf();
    return readCaseText( text.str(), path, overrides );
}

Case readCaseText( const std::string& text, const std::string& path, const std::vector<std::string>& overrides )
{
    if ( text.size() > max_case_bytes )
        throw CaseError( path + ": " + std::to_string( text.size() ) + " bytes; a case file is at most " +
                         std::to_string( max_case_bytes ) + " bytes" );
    if ( text.find_first_not_of( " \t\r\n" ) == std::string::npos )
        throw CaseError( path + ": the case file is empty (see cases/ for examples)" );
    if ( const auto nul = text.find( '\0' ); nul != std::string::npos )
        throw CaseError( path + ": a binary file, not TOML (a NUL byte at offset " + std::to_string( nul ) + ")" );
    toml::table root;
    try
    {
        root = toml::parse( std::string_view( text ), path );
    }
    catch ( const toml::parse_error& e )
    {
        std::ostringstream os;
        os << path << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
        throw CaseError( os.str() );
    }
    if ( root.empty() )
        throw CaseError( path + ": the case file holds no keys (see cases/ for examples)" );
    for ( const auto& assignment : overrides )
        applyOverride( root, assignment );

    Reader in( root, path );
    Case c;
    c.title = in.string( "title", std::string() );
    c.dim = in.integer( "dimension", 0 );
    if ( !in.has( "dimension" ) )
        in.error( "dimension", "missing (required: 2 or 3)" );
    else if ( c.dim != 2 && c.dim != 3 && in.errors().empty() )
    {
        in.error( "dimension", "must be 2 or 3 (got " + std::to_string( c.dim ) + ")" );
        c.dim = 2;
    }
    if ( c.dim != 2 && c.dim != 3 )
        c.dim = 2; // reported above; read the rest as 2D
    const int dim = c.dim;

    c.l0 = in.quantity( "particles.spacing", length_units, "length", std::nullopt );

    c.density = in.quantity( "fluid.density", density_units, "density", std::nullopt );
    c.viscosity = in.quantity( "fluid.viscosity", viscosity_units, "kinematic viscosity", std::nullopt );
    c.gravity = in.vector( "fluid.gravity", dim, acceleration_units, "acceleration", std::nullopt );

    c.preset = in.string( "method.preset", c.preset );
    const bool still = c.preset == "still_water";
    if ( c.preset == "stabilised" || still )
    {
        c.pressure_radius = 2.5;
        c.shifting = 0.03;
    }
    else if ( c.preset != "paper" )
        in.error( "method.preset", "unknown preset '" + c.preset + "' (use paper, stabilised or still_water)" );
    if ( still )
    {
        c.surface_threshold = 0.9;
        c.shifting_radius = 2.0;
    }
    const std::string gradient = in.string( "method.gradient", std::string( still ? "corrected" : "standard" ) );
    if ( gradient == "standard" )
        c.gradient = GradientKind::Standard;
    else if ( gradient == "corrected" )
        c.gradient = GradientKind::Corrected;
    else
        in.error( "method.gradient", "unknown gradient '" + gradient + "' (use standard or corrected)" );
    const std::string weight = in.string( "method.weight", std::string( "log" ) );
    if ( auto kind = weightFromName( weight ) )
        c.weight = *kind;
    else
        in.error( "method.weight", "unknown weight '" + weight + "' (use standard, log or kondo_koshizuka)" );
    const std::string source = in.string( "method.source", std::string( "improved" ) );
    if ( source == "standard" )
        c.source = SourceKind::Standard;
    else if ( source == "improved" )
        c.source = SourceKind::Improved;
    else if ( source == "mixed" )
        c.source = SourceKind::Mixed;
    else
        in.error( "method.source", "unknown source '" + source + "' (use standard, improved or mixed)" );
    c.velocity_radius = in.number( "method.velocity_radius", c.velocity_radius );
    c.pressure_radius = in.number( "method.pressure_radius", c.pressure_radius );
    c.beta = in.number( "method.beta", c.beta );
    c.gamma = in.number( "method.gamma", c.gamma );
    c.surface_threshold = in.number( "method.surface_threshold", c.surface_threshold );
    c.wall_surface_distance = in.number( "method.wall_surface_distance", c.wall_surface_distance );
    c.surface_cover = in.number( "method.surface_cover", c.surface_cover );
    // (the still-water preset's choices that need another key follow it where a case changes that key)
    c.surface_density_term =
        in.boolean( "method.surface_density_term", !( still && c.source != SourceKind::Standard ) );
    const std::string repulsion = in.string( "method.repulsion", std::string( still ? "all" : "carriers" ) );
    if ( repulsion == "carriers" || repulsion == "all" )
        c.repulsion_from_all = repulsion == "all";
    else
        in.error( "method.repulsion", "unknown repulsion '" + repulsion + "' (use carriers or all)" );
    const std::string reference =
        in.string( "method.repulsion_reference", std::string( still ? "hydrostatic" : "minimum" ) );
    if ( reference == "minimum" || reference == "hydrostatic" )
        c.repulsion_hydrostatic = reference == "hydrostatic";
    else
        in.error( "method.repulsion_reference", "unknown reference '" + reference + "' (use minimum or hydrostatic)" );
    const std::string surface_pressure =
        in.string( "method.surface_pressure", std::string( still ? "hydrostatic" : "zero" ) );
    if ( surface_pressure == "zero" || surface_pressure == "hydrostatic" )
        c.surface_pressure_hydrostatic = surface_pressure == "hydrostatic";
    else
        in.error( "method.surface_pressure", "unknown choice '" + surface_pressure + "' (use zero or hydrostatic)" );
    const std::string laplacian = in.string( "method.laplacian", std::string( still ? "hydrostatic" : "standard" ) );
    if ( laplacian == "standard" || laplacian == "hydrostatic" )
        c.laplacian_hydrostatic = laplacian == "hydrostatic";
    else
        in.error( "method.laplacian", "unknown Laplacian '" + laplacian + "' (use standard or hydrostatic)" );
    c.gravity_in_source = in.boolean( "method.gravity_in_source", !( still && c.laplacian_hydrostatic ) );
    const bool dry_walls = still && c.laplacian_hydrostatic && c.surface_pressure_hydrostatic;
    const std::string dry_wall =
        in.string( "method.dry_wall_pressure", std::string( dry_walls ? "hydrostatic" : "zero" ) );
    if ( dry_wall == "zero" || dry_wall == "hydrostatic" )
        c.dry_wall_hydrostatic = dry_wall == "hydrostatic";
    else
        in.error( "method.dry_wall_pressure", "unknown choice '" + dry_wall + "' (use zero or hydrostatic)" );
    const std::string turbulence = in.string( "method.turbulence", std::string( "none" ) );
    if ( turbulence == "none" || turbulence == "sps" )
        c.turbulence_sps = turbulence == "sps";
    else
        in.error( "method.turbulence", "unknown model '" + turbulence + "' (use none or sps)" );
    c.smagorinsky = in.number( "method.smagorinsky", c.smagorinsky );
    const std::string source_density =
        in.string( "method.source_density", std::string( still ? "compatible" : "standard" ) );
    if ( source_density == "standard" || source_density == "compatible" )
        c.source_density_compatible = source_density == "compatible";
    else
        in.error( "method.source_density",
                  "unknown choice '" + source_density + "' (use standard or compatible)" );
    // (the still-water preset takes the water's reference where its source density is the compatible one)
    const std::string source_reference = in.string(
        "method.source_reference", std::string( still && c.source_density_compatible ? "water" : "lattice" ) );
    if ( source_reference == "lattice" || source_reference == "water" )
        c.source_reference_water = source_reference == "water";
    else
        in.error( "method.source_reference", "unknown reference '" + source_reference + "' (use lattice or water)" );
    if ( c.source_reference_water && !c.source_density_compatible )
        in.error( "method.source_reference", "\"water\" needs method.source_density = \"compatible\" (the "
                                             "standard density's reference is n0 itself)" );
    c.clamp_negative_pressure = in.boolean( "method.clamp_negative_pressure", c.clamp_negative_pressure );
    c.compressibility = in.quantity( "method.compressibility", compressibility_units, "compressibility", 0.0 );
    // (the still-water preset puts an alpha that a case sets on the fluid's rows only: on the wall rows it makes a
    // 3D tank unstable)
    c.compressibility_walls = in.boolean( "method.compressibility_walls", !still );
    c.collision = in.boolean( "method.collision", c.collision );
    c.collision_distance = in.number( "method.collision_distance", c.collision_distance );
    c.wall_collision_distance = in.number( "method.wall_collision_distance", c.collision_distance );
    c.restitution = in.number( "method.restitution", c.restitution );
    c.wall_clearance = in.number( "method.wall_clearance", c.wall_clearance );
    c.shifting = in.number( "method.shifting", c.shifting );
    c.shifting_max_shift = in.number( "method.shifting_max_shift", c.shifting_max_shift );
    c.shifting_radius = in.number( "method.shifting_radius", c.shifting_radius );
    const std::string shifting_surface = in.string( "method.shifting_surface", std::string( "fixed" ) );
    if ( shifting_surface == "fixed" || shifting_surface == "tangential" )
        c.shifting_surface_tangential = shifting_surface == "tangential";
    else
        in.error( "method.shifting_surface", "unknown choice '" + shifting_surface + "' (use fixed or tangential)" );
    c.reorder_interval = in.integer( "method.reorder_interval", c.reorder_interval );
    c.neighbor_skin = in.number( "method.neighbor_skin", c.neighbor_skin );
    c.rebalance_interval = in.integer( "parallel.rebalance_interval", c.rebalance_interval );
    c.rebalance_wall_weight = in.number( "parallel.wall_weight", c.rebalance_wall_weight );

    c.cg_tolerance = in.number( "solver.tolerance", c.cg_tolerance );
    c.cg_max_iterations = in.integer( "solver.max_iterations", c.cg_max_iterations );
    c.max_unconverged_steps = in.integer( "solver.max_unconverged_steps", c.max_unconverged_steps );
    const std::string method = in.string( "solver.method", std::string( "scg" ) );
    if ( method == "scg" )
        c.pressure_solver = PressureSolver::ScaledCG;
    else if ( method == "ssor-pcg" )
        c.pressure_solver = PressureSolver::SsorPcg;
    else if ( method == "amg-pcg" )
    {
        c.pressure_solver = PressureSolver::AmgPcg;
#ifndef KMPS_HAVE_HYPRE
        in.error( "solver.method", "'amg-pcg' needs hypre: this kmps was built without it (install Debian's "
                                   "libhypre-dev and rebuild; cmake finds it)" );
#endif
    }
    else
        in.error( "solver.method", "unknown method '" + method + "' (use scg, ssor-pcg or amg-pcg)" );
    c.ssor_omega = in.number( "solver.omega", c.ssor_omega );
    c.ssor_blocks = in.integer( "solver.blocks", c.ssor_blocks );
    c.deflation = in.number( "solver.deflation", c.deflation );
    const std::string kernels = in.string( "solver.kernels", std::string( "auto" ) );
    bool known_kernels = false;
    for ( auto k : { CGKernels::Auto, CGKernels::SingleLaunch, CGKernels::ThreeKernel, CGKernels::KokkosKernels } )
        if ( kernels == cgKernelsName( k ) )
        {
            c.cg_kernels = k;
            known_kernels = true;
        }
    if ( !known_kernels )
        in.error( "solver.kernels", "unknown kernels '" + kernels +
                                        "' (use auto, single-launch, three-kernel or kokkos-kernels)" );

    c.end_time = in.quantity( "time.end", time_units, "time", std::nullopt );
    c.dt_max = in.quantity( "time.dt_max", time_units, "time", std::nullopt );
    c.dt_min = in.quantity( "time.dt_min", time_units, "time", c.dt_max / 1000.0 );
    c.courant = in.number( "time.courant", c.courant );
    c.diffusion_number = in.number( "time.diffusion_number", c.diffusion_number );
    c.max_steps = in.integer( "time.max_steps", c.max_steps );

    c.tank_size = in.vector( "tank.size", dim, length_units, "length", std::nullopt );
    c.wall_layers = in.integer( "tank.wall_layers", c.wall_layers );
    // A fluid particle half a spacing from the wall surface sees layers up to re; one more layer keeps a
    // particle pushed towards the wall from seeing the end of it (the paper: wall + 3 dummy layers for 4 l0).
    // (Clamped to the largest radius accepted, which is checked below: a cast of 1e300 to int is undefined.)
    const int needed_layers = static_cast<int>(
        std::ceil( std::clamp( std::max( c.velocity_radius, c.pressure_radius ), 0.0, max_radius ) - 1.0e-9 ) );
    c.dummy_layers = in.integer( "tank.dummy_layers", std::max( needed_layers - c.wall_layers, 0 ) );
    c.domain_top = in.quantity( "tank.headroom", length_units, "length", c.tank_size[dim - 1] );
    const std::string escape = in.string( "tank.on_escape", std::string( "remove" ) );
    if ( escape == "remove" || escape == "stop" )
        c.remove_escaped = escape == "remove";
    else
        in.error( "tank.on_escape", "unknown '" + escape + "' (use remove or stop)" );

    const std::size_t nwater = in.arraySize( "water" );
    if ( nwater == 0 && !in.has( "water" ) )
        in.error( "water", "missing (at least one [[water]] block with min and max)" );
    else if ( auto* w = nwater == 0 ? in.find( "water" )->as_array() : nullptr; w && w->empty() )
        in.error( "water", "is empty (at least one [[water]] block with min and max)" );
    for ( std::size_t b = 0; b < nwater; ++b )
    {
        const std::string key = "water[" + std::to_string( b ) + "]";
        Box box;
        box.lo = in.vector( key + ".min", dim, length_units, "length", std::nullopt );
        box.hi = in.vector( key + ".max", dim, length_units, "length", std::nullopt );
        c.water.push_back( box );
    }

    c.output_interval = in.quantity( "output.interval", time_units, "time", std::nullopt );
    c.progress_interval = in.integer( "output.progress_interval", c.progress_interval );
    c.checkpoint_interval = in.quantity( "output.checkpoint_interval", time_units, "time", 10.0 * c.output_interval );
    c.front_gap = in.number( "output.front_gap", c.front_gap );
    c.column_width = in.quantity( "output.column_width", length_units, "length", 0.0 );
    c.front_band = in.quantity( "output.front_band", length_units, "length", 0.0 );
    c.surface = in.boolean( "output.surface", c.surface );
    c.surface_spacing = in.quantity( "output.surface_spacing", length_units, "length", c.l0 / ( dim == 3 ? 2.0 : 4.0 ) );
    c.surface_radius = in.quantity( "output.surface_radius", length_units, "length", 2.0 * c.l0 );
    c.surface_level = in.number( "output.surface_level", c.surface_level );
    const std::size_t nprobe = in.arraySize( "output.probe" );
    for ( std::size_t k = 0; k < nprobe; ++k )
    {
        const std::string key = "output.probe[" + std::to_string( k ) + "]";
        Probe probe;
        probe.name = in.string( key + ".name", std::nullopt );
        probe.position = in.vector( key + ".position", dim, length_units, "length", std::nullopt );
        c.probes.push_back( probe );
    }
    in.reportUnknown();

    // Without probes in the file: the paper's two (Fig. 2b), one on the floor under the middle of the first water
    // block and one on the far wall the front strikes, 5 l0 above the floor (at most the tank's height: the
    // resolved case lists them, and a point outside the tank is refused); in 3D both on the mid-plane.
    if ( nprobe == 0 && !c.water.empty() && c.l0 > 0.0 )
    {
        const int up = dim - 1;
        Probe floor{ "floor", { 0.0, 0.0, 0.0 } }, wall{ "wall", { 0.0, 0.0, 0.0 } };
        floor.position[0] = 0.5 * ( c.water[0].lo[0] + c.water[0].hi[0] );
        wall.position[0] = c.tank_size[0];
        wall.position[up] = std::min( 5.0 * c.l0, c.tank_size[up] );
        if ( dim == 3 )
            floor.position[1] = wall.position[1] = 0.5 * c.tank_size[1];
        c.probes = { floor, wall };
    }

    // Values, checked only once every key has been read.
    auto positive = [&]( const std::string& key, const double v, const char* unit ) {
        if ( !( v > 0.0 ) )
            in.error( key, "must be positive (got " + withUnit( v, unit ) + ")" );
    };
    auto within = [&]( const std::string& key, const double v, const double lo, const double hi ) {
        if ( !( v >= lo && v <= hi ) )
            in.error( key, "must lie in [" + shortest( lo ) + ", " + shortest( hi ) + "] (got " + shortest( v ) +
                               ")" );
    };
    if ( in.has( "particles.spacing" ) )
        positive( "particles.spacing", c.l0, "m" );
    if ( in.has( "fluid.density" ) )
        positive( "fluid.density", c.density, "kg/m^3" );
    if ( in.has( "fluid.viscosity" ) )
        positive( "fluid.viscosity", c.viscosity, "m^2/s" );
    if ( in.has( "time.end" ) )
        positive( "time.end", c.end_time, "s" );
    if ( in.has( "time.dt_max" ) )
        positive( "time.dt_max", c.dt_max, "s" );
    if ( in.has( "time.dt_max" ) && !( c.dt_min >= 0.0 && c.dt_min < c.dt_max ) )
        in.error( "time.dt_min", "must be at least 0 s and below time.dt_max" );
    if ( c.max_unconverged_steps < 1 )
        in.error( "solver.max_unconverged_steps", "must be at least 1" );
    if ( in.has( "output.interval" ) )
        positive( "output.interval", c.output_interval, "s" );
    if ( !( c.checkpoint_interval >= 0.0 && std::isfinite( c.checkpoint_interval ) ) )
        in.error( "output.checkpoint_interval", "must be a time of 0 s (none) or more" );
    // On the initial lattice the nearest neighbours lie exactly one spacing away, and the weights count r < re
    // only: with re <= l0 a particle has no neighbour, n0 = 0 and lambda = 0/0 (the first step blows up). Above
    // max_radius a 3D row would hold thousands of neighbours (4/3 pi 10^3 = 4,189 at 10 l0).
    for ( const auto& [key, re] : { std::pair{ "method.velocity_radius", c.velocity_radius },
                                    std::pair{ "method.pressure_radius", c.pressure_radius } } )
        if ( !( re > 1.0 ) )
            in.error( key, "must exceed 1 spacing (got " + shortest( re ) + "): the nearest lattice neighbours " +
                               "are 1 l0 away and count only when r < re, so a radius of 1 l0 or less leaves " +
                               "every particle without neighbours (n0 = 0)" );
        else if ( !( re <= max_radius ) )
            in.error( key, "must not exceed " + shortest( max_radius ) + " spacings (got " + shortest( re ) +
                               "): the neighbour lists grow as the radius cubed in 3D" );
    within( "method.beta", c.beta, 0.0, 1.0 );
    within( "method.smagorinsky", c.smagorinsky, 0.0, 1.0 );
    within( "method.gamma", c.gamma, 0.0, 1.0 );
    within( "method.surface_threshold", c.surface_threshold, 0.0, 1.0 );
    within( "method.wall_surface_distance", c.wall_surface_distance, 0.0, c.pressure_radius );
    within( "method.surface_cover", c.surface_cover, 0.0, c.pressure_radius );
    if ( !c.surface_density_term && c.source == SourceKind::Standard )
        in.error( "method.surface_density_term", "applies to the density term gamma (n - n0) of Eq. 7 or of the mixed "
                                                 "source: it needs method.source = \"improved\" or \"mixed\" (the "
                                                 "standard source is that term alone)" );
    if ( c.dry_wall_hydrostatic && !( c.surface_pressure_hydrostatic && c.laplacian_hydrostatic ) )
        in.error( "method.dry_wall_pressure", "\"hydrostatic\" extrapolates the surface fluid's pressure by rho g: it "
                                              "needs method.surface_pressure = \"hydrostatic\" and method.laplacian = "
                                              "\"hydrostatic\"" );
    if ( !c.gravity_in_source && !c.laplacian_hydrostatic )
        in.error( "method.gravity_in_source", "false needs method.laplacian = \"hydrostatic\", whose rows hold the "
                                              "water up against gravity (without, nothing would: the water sinks)" );
    if ( c.repulsion_from_all && c.gradient != GradientKind::Corrected )
        in.error( "method.repulsion", "\"all\" is a choice of the corrected gradient: it needs method.gradient = "
                                      "\"corrected\" (Eq. 5 as the paper writes it sums over the pressure carriers)" );
    if ( c.repulsion_hydrostatic && c.gradient != GradientKind::Corrected )
        in.error( "method.repulsion_reference", "\"hydrostatic\" is a choice of the corrected gradient: it needs "
                                                "method.gradient = \"corrected\"" );
    within( "method.collision_distance", c.collision_distance, 0.0, 1.0 );
    within( "method.wall_collision_distance", c.wall_collision_distance, 0.0, 1.0 );
    within( "method.restitution", c.restitution, 0.0, 1.0 );
    within( "method.wall_clearance", c.wall_clearance, 0.0, 0.5 );
    within( "method.shifting", c.shifting, 0.0, 1.0 );
    within( "method.shifting_max_shift", c.shifting_max_shift, 0.0, 0.5 );
    // The shifting takes its neighbors from the pressure list: rs cannot reach beyond the pressure radius.
    if ( c.shifting_radius == 0.0 )
        c.shifting_radius = c.pressure_radius;
    else if ( !( c.shifting_radius >= 1.0 && c.shifting_radius <= c.pressure_radius ) )
        in.error( "method.shifting_radius", "must be between 1 and method.pressure_radius (" +
                                                std::to_string( c.pressure_radius ) + ") l0, or 0 for the pressure radius" );
    if ( c.compressibility < 0.0 )
        in.error( "method.compressibility", "must not be negative" );
    if ( c.reorder_interval < 0 )
        in.error( "method.reorder_interval", "must not be negative (0: never reorder)" );
    if ( !( c.neighbor_skin >= 0.0 && c.neighbor_skin <= 4.0 ) )
        in.error( "method.neighbor_skin", "must be between 0 and 4 (in units of the spacing)" );
    if ( c.rebalance_interval < 0 )
        in.error( "parallel.rebalance_interval", "must not be negative (0: never rebalance)" );
    within( "parallel.wall_weight", c.rebalance_wall_weight, 0.0, 1.0 );
    if ( !( c.cg_tolerance > 0.0 && c.cg_tolerance < 1.0 ) )
        in.error( "solver.tolerance", "must lie in (0, 1)" );
    if ( c.cg_max_iterations < 1 )
        in.error( "solver.max_iterations", "must be at least 1" );
    if ( !( c.ssor_omega > 0.0 && c.ssor_omega < 2.0 ) )
        in.error( "solver.omega", "must lie in (0, 2) (SSOR is a symmetric positive definite preconditioner there)" );
    if ( !( c.deflation == 0.0 || ( c.deflation >= 2.0 && c.deflation <= 64.0 ) ) )
        in.error( "solver.deflation", "must be 0 (no deflation) or an aggregate side of 2 to 64 spacings" );
    if ( c.deflation > 0.0 && c.pressure_solver != PressureSolver::ScaledCG )
        in.error( "solver.deflation", "deflates the scaled CG only (solver.method = \"scg\")" );
    if ( c.ssor_blocks < 0 )
        in.error( "solver.blocks", "must not be negative (0: the backend's default)" );
    within( "time.courant", c.courant, 1.0e-6, 1.0 );
    within( "time.diffusion_number", c.diffusion_number, 1.0e-6, 0.5 );
    if ( c.max_steps < 0 )
        in.error( "time.max_steps", "must not be negative (0: no limit)" );
    if ( c.progress_interval < 1 )
        in.error( "output.progress_interval", "must be at least 1" );
    if ( !( c.front_gap > 0.0 ) )
        in.error( "output.front_gap", "must be positive" );
    if ( c.column_width < 0.0 )
        in.error( "output.column_width", "must not be negative" );
    if ( c.front_band < 0.0 )
        in.error( "output.front_band", "must not be negative (0: the whole width)" );
    else if ( c.front_band > 0.0 && dim != 3 )
        in.error( "output.front_band", "only a 3D case has a mid-plane" );
    if ( in.has( "output.surface_spacing" ) )
        positive( "output.surface_spacing", c.surface_spacing, "m" );
    if ( in.has( "output.surface_radius" ) )
        positive( "output.surface_radius", c.surface_radius, "m" );
    if ( c.surface_radius > 0.0 && c.surface_spacing > c.surface_radius )
        in.error( "output.surface_spacing", "must not exceed output.surface_radius (" +
                                                withUnit( c.surface_radius, "m" ) + ")" );
    if ( !( c.surface_level > 0.0 && c.surface_level < 1.0 ) )
        in.error( "output.surface_level", "must lie in (0, 1): the colour field is 1 inside the water" );
    if ( in.has( "tank.size" ) )
        for ( int d = 0; d < dim; ++d )
            if ( !( c.tank_size[d] > 0.0 ) )
                in.error( "tank.size[" + std::to_string( d ) + "]", "the tank is empty or inverted (size " +
                                                                         withUnit( c.tank_size[d], "m" ) + ")" );
    if ( c.wall_layers < 1 )
        in.error( "tank.wall_layers", "must be at least 1" );
    const bool radii_valid = c.velocity_radius > 1.0 && c.velocity_radius <= max_radius &&
                             c.pressure_radius > 1.0 && c.pressure_radius <= max_radius;
    if ( c.dummy_layers < 0 )
        in.error( "tank.dummy_layers", "must not be negative" );
    else if ( radii_valid && c.wall_layers + c.dummy_layers < needed_layers )
        in.error( "tank.dummy_layers", "walls of " + std::to_string( c.wall_layers + c.dummy_layers ) +
                                           " layers do not fill the largest radius; at least " +
                                           std::to_string( needed_layers ) + " layers are needed" );
    if ( c.domain_top < 0.0 )
        in.error( "tank.headroom", "must not be negative" );
    const double tol = 1.0e-9 * std::max( c.l0, 1.0e-300 );
    for ( std::size_t b = 0; b < c.water.size(); ++b )
        for ( int d = 0; d < dim; ++d )
        {
            const std::string key = "water[" + std::to_string( b ) + "]";
            const auto& box = c.water[b];
            if ( !( box.hi[d] > box.lo[d] ) )
                in.error( key + ".max", "the block is empty or inverted on axis " + std::to_string( d ) +
                                            " (max <= min)" );
            else if ( box.lo[d] < -tol || box.hi[d] > c.tank_size[d] + tol )
                in.error( key, "the block lies outside the tank on axis " + std::to_string( d ) + " ([" +
                                   withUnit( box.lo[d], "m" ) + ", " + withUnit( box.hi[d], "m" ) +
                                   "] is not within [0 m, " + withUnit( c.tank_size[d], "m" ) + "])" );
            else if ( c.l0 > 0.0 && box.hi[d] - box.lo[d] < c.l0 * ( 1.0 - 1.0e-9 ) )
                in.error( key, "the block is thinner than one particle spacing on axis " + std::to_string( d ) );
        }

    // Probes are points of the tank (the paper's sit on its floor and wall): one outside would silently report
    // the pressure of whichever particle happens to be nearest. Their names become CSV column names.
    std::set<std::string> probe_names;
    for ( std::size_t k = 0; k < nprobe && k < c.probes.size(); ++k )
    {
        const std::string key = "output.probe[" + std::to_string( k ) + "]";
        const auto& probe = c.probes[k];
        if ( in.has( key + ".name" ) )
        {
            if ( probe.name.empty() || probe.name.find_first_of( ",\"\r\n" ) != std::string::npos )
                in.error( key + ".name", "'" + probe.name + "' must be non-empty and hold no comma, quote or newline "
                                         "(it names the columns of probes.csv)" );
            else if ( !probe_names.insert( probe.name ).second )
                in.error( key + ".name", "'" + probe.name + "' names two probes" );
        }
        if ( !in.has( key + ".position" ) || !in.has( "tank.size" ) )
            continue;
        for ( int d = 0; d < dim; ++d )
            if ( !( probe.position[d] >= -tol && probe.position[d] <= c.tank_size[d] + tol ) )
            {
                in.error( key + ".position", "the point lies outside the tank on axis " + std::to_string( d ) + " (" +
                                                 withUnit( probe.position[d], "m" ) + " is not within [0 m, " +
                                                 withUnit( c.tank_size[d], "m" ) + "])" );
                break;
            }
    }

    const bool valid = in.errors().empty();
    // The time loop. Each step starts from dt_max at rest (the CFL condition bounds dt by the speed, which is 0
    // at t = 0), and the viscous limit diffusion_number l0^2 / nu; the lower bound on the steps follows.
    if ( valid )
    {
        const double dt_bound = std::min( c.dt_max, c.diffusion_number * c.l0 * c.l0 / c.viscosity );
        const double steps = c.end_time / dt_bound;
        if ( c.max_steps == 0 && steps > max_steps_estimate )
            in.error( "time.end", withUnit( c.end_time, "s" ) + " takes at least " + countText( steps ) +
                                      " steps of dt <= " + withUnit( dt_bound, "s" ) + " (" +
                                      ( dt_bound < c.dt_max ? "the viscous limit diffusion_number l0^2 / nu"
                                                            : "time.dt_max" ) +
                                      "), more than " + countText( max_steps_estimate ) +
                                      ": shorten it or bound the run with time.max_steps" );
        else if ( c.end_time < dt_bound )
            in.error( "time.end", withUnit( c.end_time, "s" ) + " is shorter than one step (" +
                                      withUnit( dt_bound, "s" ) + "): the run would stop at t = " +
                                      withUnit( dt_bound, "s" ) );
        // From rest, one step of dt gives the fluid the speed g dt: for the CFL condition (g dt) dt / l0 <= C to
        // hold on that first step, dt_max <= sqrt(C l0 / g). (dt_max = 1 s gave a "finished" run of one step.)
        const double g = std::sqrt( c.gravity[0] * c.gravity[0] + c.gravity[1] * c.gravity[1] +
                                    c.gravity[2] * c.gravity[2] );
        const double dt_first = g > 0.0 ? std::sqrt( c.courant * c.l0 / g ) : INFINITY;
        if ( c.dt_max > dt_first )
            in.error( "time.dt_max", withUnit( c.dt_max, "s" ) + " is too long for the first step from rest: " +
                                         "gravity gives the fluid g dt_max in it, and the Courant number " +
                                         shortest( c.courant ) + " then needs dt_max <= sqrt(courant l0 / g) = " +
                                         withUnit( dt_first, "s" ) );
        // Run.cpp steps the next output time by the interval until it passes t: an interval far below the end
        // time is a hang (1e-300 s), or a frame every step for ever.
        const double frames = c.end_time / c.output_interval;
        if ( frames > max_frames )
            in.error( "output.interval", withUnit( c.output_interval, "s" ) + " gives " + countText( frames ) +
                                             " frames up to time.end = " + withUnit( c.end_time, "s" ) +
                                             ", more than " + countText( max_frames ) );
    }

    // The particles, counted from the geometry before anything is allocated.
    if ( valid )
    {
        const Footprint f = footprint( c );
        for ( std::size_t b = 0; b < c.water.size(); ++b )
            if ( f.block_fluid[b] == 0.0 )
                in.error( "water[" + std::to_string( b ) + "]",
                          "the block holds no lattice point (centres (i + 1/2) l0, l0 = " + withUnit( c.l0, "m" ) +
                              ", strictly inside min and max, within the tank)" );
        if ( f.fluid == 0.0 )
            in.error( "water", "the blocks hold no fluid particle" );
        for ( const auto& [key, why] : checkLimits( c, f ) )
            in.error( key, why );
    }

    if ( !in.errors().empty() )
    {
        std::string all;
        for ( const auto& e : in.errors() )
            all += ( all.empty() ? "" : "\n" ) + e;
        throw CaseError( all );
    }
    return c;
}

Footprint footprint( const Case& c )
{
    Footprint f;
    const int dim = c.dim;
    const int up = dim - 1;
    double inner[3] = { 1.0, 1.0, 1.0 };
    for ( int d = 0; d < dim; ++d )
        inner[d] = std::floor( c.tank_size[d] / c.l0 + 1.0e-9 );
    // Lattice points within k layers of the inner box (open at the top), as Geometry.cpp lays them.
    auto box = [&]( const double k ) {
        double n = 1.0;
        for ( int d = 0; d < dim; ++d )
            n *= inner[d] + ( d == up ? k : 2.0 * k );
        return n;
    };
    const double inside = box( 0 );
    f.wall = box( c.wall_layers ) - inside;
    f.dummy = box( c.wall_layers + c.dummy_layers ) - box( c.wall_layers );

    // Fluid: the union of the blocks' index boxes. Up to 16 blocks exactly, by the cells between their edges;
    // beyond, the sum (an upper bound where blocks overlap).
    std::vector<std::array<std::pair<double, double>, 3>> ranges;
    for ( const auto& b : c.water )
    {
        std::array<std::pair<double, double>, 3> r{ std::pair{ 0.0, 1.0 }, std::pair{ 0.0, 1.0 }, std::pair{ 0.0, 1.0 } };
        double n = 1.0;
        for ( int d = 0; d < dim; ++d )
        {
            r[d] = latticeRange( b.lo[d], b.hi[d], c.l0, inner[d] );
            n *= r[d].second - r[d].first;
        }
        f.block_fluid.push_back( n );
        ranges.push_back( r );
    }
    if ( ranges.size() <= 16 )
    {
        std::vector<double> edges[3];
        for ( int d = 0; d < 3; ++d )
        {
            for ( const auto& r : ranges )
                edges[d].insert( edges[d].end(), { r[d].first, r[d].second } );
            std::sort( edges[d].begin(), edges[d].end() );
            edges[d].erase( std::unique( edges[d].begin(), edges[d].end() ), edges[d].end() );
        }
        for ( std::size_t i = 0; i + 1 < edges[0].size(); ++i )
            for ( std::size_t j = 0; j + 1 < edges[1].size(); ++j )
                for ( std::size_t k = 0; k + 1 < edges[2].size(); ++k )
                {
                    const double x = edges[0][i], y = edges[1][j], z = edges[2][k];
                    for ( const auto& r : ranges )
                        if ( x >= r[0].first && x < r[0].second && y >= r[1].first && y < r[1].second &&
                             z >= r[2].first && z < r[2].second )
                        {
                            f.fluid += ( edges[0][i + 1] - x ) * ( edges[1][j + 1] - y ) * ( edges[2][k + 1] - z );
                            break;
                        }
                }
    }
    else
    {
        for ( const double n : f.block_fluid )
            f.fluid += n;
        f.fluid = std::min( f.fluid, inside );
    }
    f.particles = f.fluid + f.wall + f.dummy;

    // Neighbour lists: the velocity radius for fluid rows, the pressure radius for fluid and wall rows, each
    // reaching the skin further (NeighborList.hpp); inner rows of a full lattice are the most a row holds at t = 0.
    const double nv = latticeNeighbours( dim, c.velocity_radius + c.neighbor_skin );
    const double np = latticeNeighbours( dim, c.pressure_radius + c.neighbor_skin );
    f.velocity_entries = f.fluid * nv;
    f.pressure_entries = ( f.fluid + f.wall ) * np;

    // The neighbour grid (cells no narrower than l0, over the tank, its walls and the headroom) and the surface
    // grid over the same box, at its own spacing (an upper bound: it covers the fluid's bounding box).
    const Box domain = [&] {
        Box b;
        const double thick = ( c.wall_layers + c.dummy_layers ) * c.l0;
        for ( int d = 0; d < dim; ++d )
        {
            b.lo[d] = -thick;
            b.hi[d] = c.tank_size[d] + thick;
        }
        b.hi[up] = c.tank_size[up] + c.domain_top;
        return b;
    }();
    f.cells = 1.0;
    f.surface_nodes = c.surface ? 1.0 : 0.0;
    for ( int d = 0; d < dim; ++d )
    {
        f.cells *= ( domain.hi[d] - domain.lo[d] ) / c.l0 + 1.0;
        if ( c.surface )
            f.surface_nodes *= ( c.tank_size[d] + 2.0 * ( c.surface_radius + c.surface_spacing ) ) / c.surface_spacing + 1.0;
    }

    // Bytes: 600 per particle (state, predicted state, number densities, PPE vectors, cell indices), 12 per
    // velocity-list entry and 24 per pressure-list entry of a fluid row (packed list + rows of spare capacity,
    // and the PPE matrix row, value and column), 12 per pressure entry of a wall row; 24 per neighbour cell (three
    // blocks, offsets and cursor) and per surface node (the colour field and the edge vertices). Against
    // `kmps bench`'s solver arrays (Solver::memoryBytes): 2D dam break 3.99 MB estimated / 3.25 MB measured, 3D
    // at l0 = 0.018 m 214 / 157 MB, at 0.036 m 34.2 / 23.7 MB: 23-44 % above, on the safe side.
    f.solver_bytes = 600.0 * f.particles + f.fluid * ( 12.0 * nv + 24.0 * np ) + f.wall * 12.0 * np + 24.0 * f.cells;
    f.surface_bytes = 24.0 * f.surface_nodes;
    // The host keeps the initial particles and a snapshot for each frame (x, u: 48 B; p, n: 16 B; type, id: 12 B).
    f.host_bytes = 2.0 * 76.0 * f.particles;
    return f;
}

std::vector<std::pair<std::string, std::string>> checkLimits( const Case& c, const Footprint& f )
{
    std::vector<std::pair<std::string, std::string>> errors;
    const auto fits = []( const double n ) { return n <= double( INT_MAX ); };
    const std::string limit = " (the solver's int indices reach 2^31 - 1)";
    const std::string counts = countText( f.particles ) + " particles (" + countText( f.fluid ) + " fluid), about " +
                               bytesText( f.solver_bytes + f.surface_bytes + f.host_bytes ) + " of memory by kmps' estimate";
    if ( !fits( f.particles ) || !fits( f.velocity_entries ) || !fits( f.pressure_entries ) )
    {
        errors.emplace_back( "particles.spacing",
                             withUnit( c.l0, "m" ) + " in this tank gives " + counts + "; " +
                                 ( fits( f.particles ) ? "the neighbour lists would hold " +
                                                             countText( f.velocity_entries + f.pressure_entries ) +
                                                             " entries"
                                                       : std::string( "that many particles" ) ) +
                                 ", beyond what kmps can index" + limit );
        return errors; // the grids below are then too large as well, for the same reason
    }
    if ( !fits( f.cells ) )
        errors.emplace_back( "tank.headroom", "the neighbour grid over the tank and " +
                                                  withUnit( c.domain_top, "m" ) + " of headroom would have " +
                                                  countText( f.cells ) + " cells" + limit );
    else if ( !fits( f.surface_nodes ) )
        errors.emplace_back( "output.surface_spacing", withUnit( c.surface_spacing, "m" ) +
                                                           " gives a surface grid of up to " +
                                                           countText( f.surface_nodes ) + " nodes" + limit );
    return errors;
}

double hostMemoryAvailable()
{
    // MemAvailable (what can be allocated without swapping), else all physical memory.
    std::ifstream meminfo( "/proc/meminfo" );
    std::string name;
    double kb = 0.0;
    std::string unit;
    while ( meminfo >> name >> kb >> unit )
        if ( name == "MemAvailable:" )
            return kb * 1024.0;
    const long pages = sysconf( _SC_PHYS_PAGES ), page = sysconf( _SC_PAGE_SIZE );
    return pages > 0 && page > 0 ? double( pages ) * double( page ) : 0.0;
}

std::string checkMemory( const Case& c, const bool device_backend, const double host_available,
                         const double device_available )
{
    const Footprint f = footprint( c );
    auto refuse = [&]( const double need, const char* where, const double have ) -> std::string {
        if ( have <= 0.0 || need <= have )
            return "";
        return "key 'particles.spacing': " + withUnit( c.l0, "m" ) + " gives " + countText( f.particles ) +
               " particles (" + countText( f.fluid ) + " fluid, " + countText( f.wall + f.dummy ) +
               " wall and dummy), about " + bytesText( need ) + " of " + where + " memory by kmps' estimate (" +
               countText( std::round( need / f.particles ) ) + " B per particle); " + bytesText( have ) +
               " is available";
    };
    if ( !device_backend )
        return refuse( f.solver_bytes + f.surface_bytes + f.host_bytes, "host", host_available );
    if ( auto why = refuse( f.host_bytes, "host", host_available ); !why.empty() )
        return why;
    return refuse( f.solver_bytes + f.surface_bytes, "device", device_available );
}

std::string resolvedCaseToml( const Case& c )
{
    auto vec = [&]( const Vec3& v, const char* unit ) {
        toml::array a;
        for ( int d = 0; d < c.dim; ++d )
            a.push_back( withUnit( v[d], unit ) );
        return a;
    };
    toml::table t;
    t.insert( "title", c.title );
    t.insert( "dimension", c.dim );
    t.insert( "particles", toml::table{ { "spacing", withUnit( c.l0, "m" ) } } );
    t.insert( "fluid", toml::table{ { "density", withUnit( c.density, "kg/m^3" ) },
                                    { "viscosity", withUnit( c.viscosity, "m^2/s" ) },
                                    { "gravity", vec( c.gravity, "m/s^2" ) } } );
    t.insert( "method", toml::table{ { "preset", c.preset },
                                     { "gradient", gradientName( c.gradient ) },
                                     { "weight", weightName( c.weight ) },
                                     { "source", sourceName( c.source ) },
                                     { "velocity_radius", c.velocity_radius },
                                     { "pressure_radius", c.pressure_radius },
                                     { "beta", c.beta },
                                     { "gamma", c.gamma },
                                     { "surface_threshold", c.surface_threshold },
                                     { "wall_surface_distance", c.wall_surface_distance },
                                     { "surface_cover", c.surface_cover },
                                     { "surface_density_term", c.surface_density_term },
                                     { "gravity_in_source", c.gravity_in_source },
                                     { "repulsion", c.repulsion_from_all ? "all" : "carriers" },
                                     { "repulsion_reference", c.repulsion_hydrostatic ? "hydrostatic" : "minimum" },
                                     { "laplacian", c.laplacian_hydrostatic ? "hydrostatic" : "standard" },
                                     { "surface_pressure", c.surface_pressure_hydrostatic ? "hydrostatic" : "zero" },
                                     { "dry_wall_pressure", c.dry_wall_hydrostatic ? "hydrostatic" : "zero" },
                                     { "turbulence", c.turbulence_sps ? "sps" : "none" },
                                     { "smagorinsky", c.smagorinsky },
                                     { "source_density", c.source_density_compatible ? "compatible" : "standard" },
                                     { "clamp_negative_pressure", c.clamp_negative_pressure },
                                     { "compressibility", withUnit( c.compressibility, "1/Pa" ) },
                                     { "compressibility_walls", c.compressibility_walls },
                                     { "source_reference", c.source_reference_water ? "water" : "lattice" },
                                     { "collision", c.collision },
                                     { "collision_distance", c.collision_distance },
                                     { "wall_collision_distance", c.wall_collision_distance },
                                     { "restitution", c.restitution },
                                     { "wall_clearance", c.wall_clearance },
                                     { "shifting", c.shifting },
                                     { "shifting_max_shift", c.shifting_max_shift },
                                     { "shifting_radius", c.shifting_radius },
                                     { "shifting_surface", c.shifting_surface_tangential ? "tangential" : "fixed" },
                                     { "reorder_interval", c.reorder_interval },
                                     { "neighbor_skin", c.neighbor_skin } } );
    t.insert( "solver", toml::table{ { "tolerance", c.cg_tolerance },
                                     { "max_iterations", c.cg_max_iterations },
                                     { "max_unconverged_steps", c.max_unconverged_steps },
                                     { "method", c.pressure_solver == PressureSolver::ScaledCG  ? "scg"
                                                 : c.pressure_solver == PressureSolver::SsorPcg ? "ssor-pcg"
                                                                                                : "amg-pcg" },
                                     { "omega", c.ssor_omega },
                                     { "blocks", c.ssor_blocks },
                                     { "deflation", c.deflation },
                                     { "kernels", cgKernelsName( c.cg_kernels ) } } );
    t.insert( "time", toml::table{ { "end", withUnit( c.end_time, "s" ) },
                                   { "dt_max", withUnit( c.dt_max, "s" ) },
                                   { "dt_min", withUnit( c.dt_min, "s" ) },
                                   { "courant", c.courant },
                                   { "diffusion_number", c.diffusion_number },
                                   { "max_steps", c.max_steps } } );
    t.insert( "tank", toml::table{ { "size", vec( c.tank_size, "m" ) },
                                   { "wall_layers", c.wall_layers },
                                   { "dummy_layers", c.dummy_layers },
                                   { "headroom", withUnit( c.domain_top, "m" ) },
                                   { "on_escape", c.remove_escaped ? "remove" : "stop" } } );
    toml::array water;
    for ( const auto& b : c.water )
        water.push_back( toml::table{ { "min", vec( b.lo, "m" ) }, { "max", vec( b.hi, "m" ) } } );
    t.insert( "water", water );
    toml::array probes;
    for ( const auto& p : c.probes )
        probes.push_back( toml::table{ { "name", p.name }, { "position", vec( p.position, "m" ) } } );
    toml::table output{ { "interval", withUnit( c.output_interval, "s" ) },
                        { "checkpoint_interval", withUnit( c.checkpoint_interval, "s" ) },
                        { "progress_interval", c.progress_interval },
                        { "front_gap", c.front_gap },
                        { "column_width", withUnit( c.column_width, "m" ) },
                        { "front_band", withUnit( c.front_band, "m" ) },
                        { "surface", c.surface },
                        { "surface_spacing", withUnit( c.surface_spacing, "m" ) },
                        { "surface_radius", withUnit( c.surface_radius, "m" ) },
                        { "surface_level", c.surface_level } };
    output.insert( "probe", probes );
    t.insert( "output", output );
    t.insert( "parallel", toml::table{ { "rebalance_interval", c.rebalance_interval },
                                       { "wall_weight", c.rebalance_wall_weight } } );
    std::ostringstream os;
    os << "# kmps resolved case: every value the run used, in SI units\n";
    printToml( os, t, "" );
    return os.str();
}

} // namespace kmps
