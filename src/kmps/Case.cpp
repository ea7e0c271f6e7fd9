#include <kmps/Case.hpp>

#include <toml++/toml.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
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

std::string withUnit( const double value, const char* unit )
{
    char buf[64];
    std::snprintf( buf, sizeof buf, "%.17g %s", value, unit );
    return buf;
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
        if ( !was_used )
            _used.erase( key );
        if ( !node )
            return 0;
        if ( auto* array = node->as_array() )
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
                            std::to_string( node.value<double>().value_or( 0.0 ) ) + " " + units.begin()->first +
                            "\" (units: " + unitList( units ) + ")" );
            return 0.0;
        }
        if ( !node.is_string() )
        {
            error( key, std::string( "must be a " ) + kind + " string such as \"1 " + units.begin()->first + "\"" );
            return 0.0;
        }
        const std::string text = *node.value<std::string>();
        const char* begin = text.c_str();
        char* end = nullptr;
        const double value = std::strtod( begin, &end );
        if ( end == begin )
        {
            error( key, "'" + text + "' does not start with a number" );
            return 0.0;
        }
        std::string unit( end );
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
        return *node->value<double>();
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
        return static_cast<int>( *node->value<int64_t>() );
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
                walk( *sub, key + "." );
            else if ( auto* array = node.as_array(); array && array->is_array_of_tables() && !array->empty() )
            {
                for ( std::size_t i = 0; i < array->size(); ++i )
                    walk( *array->get( i )->as_table(), key + "[" + std::to_string( i ) + "]." );
            }
            else if ( !_used.count( key ) )
                error( key, "unknown key" );
        }
    }

    toml::table& _root;
    std::string _file;
    std::set<std::string> _used;
    std::vector<std::string> _errors;
};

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

} // namespace

const char* sourceName( const SourceKind kind ) { return kind == SourceKind::Standard ? "standard" : "improved"; }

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
    return readCaseText( std::nullopt, path, overrides );
}

Case readCaseText( const std::optional<std::string>& text, const std::string& path,
                   const std::vector<std::string>& overrides )
{
    toml::table root;
    try
    {
        root = text ? toml::parse( *text, path ) : toml::parse_file( path );
    }
    catch ( const toml::parse_error& e )
    {
        std::ostringstream os;
        os << path << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
        throw CaseError( os.str() );
    }
    for ( const auto& assignment : overrides )
        applyOverride( root, assignment );

    Reader in( root, path );
    Case c;
    c.title = in.string( "title", std::string() );
    c.dim = in.integer( "dimension", 0 );
    if ( !in.has( "dimension" ) )
        in.error( "dimension", "missing (required: 2 or 3)" );
    else if ( c.dim != 2 && c.dim != 3 )
    {
        in.error( "dimension", "must be 2 or 3 (got " + std::to_string( c.dim ) + ")" );
        c.dim = 2;
    }
    const int dim = c.dim;

    c.l0 = in.quantity( "particles.spacing", length_units, "length", std::nullopt );

    c.density = in.quantity( "fluid.density", density_units, "density", std::nullopt );
    c.viscosity = in.quantity( "fluid.viscosity", viscosity_units, "kinematic viscosity", std::nullopt );
    c.gravity = in.vector( "fluid.gravity", dim, acceleration_units, "acceleration", std::nullopt );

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
    else
        in.error( "method.source", "unknown source '" + source + "' (use standard or improved)" );
    c.velocity_radius = in.number( "method.velocity_radius", c.velocity_radius );
    c.pressure_radius = in.number( "method.pressure_radius", c.pressure_radius );
    c.beta = in.number( "method.beta", c.beta );
    c.gamma = in.number( "method.gamma", c.gamma );
    c.surface_threshold = in.number( "method.surface_threshold", c.surface_threshold );
    c.clamp_negative_pressure = in.boolean( "method.clamp_negative_pressure", c.clamp_negative_pressure );
    c.compressibility = in.quantity( "method.compressibility", compressibility_units, "compressibility", 0.0 );
    c.collision = in.boolean( "method.collision", c.collision );
    c.collision_distance = in.number( "method.collision_distance", c.collision_distance );
    c.restitution = in.number( "method.restitution", c.restitution );
    c.reorder_interval = in.integer( "method.reorder_interval", c.reorder_interval );
    c.neighbor_skin = in.number( "method.neighbor_skin", c.neighbor_skin );

    c.cg_tolerance = in.number( "solver.tolerance", c.cg_tolerance );
    c.cg_max_iterations = in.integer( "solver.max_iterations", c.cg_max_iterations );
    c.max_unconverged_steps = in.integer( "solver.max_unconverged_steps", c.max_unconverged_steps );
    const std::string method = in.string( "solver.method", std::string( "scg" ) );
    if ( method == "scg" )
        c.pressure_solver = PressureSolver::ScaledCG;
    else if ( method == "amg-pcg" )
    {
        c.pressure_solver = PressureSolver::AmgPcg;
#ifndef KMPS_HAVE_HYPRE
        in.error( "solver.method", "'amg-pcg' needs hypre: this kmps was built without it (install Debian's "
                                   "libhypre-dev and rebuild; cmake finds it)" );
#endif
    }
    else
        in.error( "solver.method", "unknown method '" + method + "' (use scg or amg-pcg)" );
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
    const int needed_layers = static_cast<int>( std::ceil( std::max( c.velocity_radius, c.pressure_radius ) - 1.0e-9 ) );
    c.dummy_layers = in.integer( "tank.dummy_layers", std::max( needed_layers - c.wall_layers, 0 ) );
    c.domain_top = in.quantity( "tank.headroom", length_units, "length", c.tank_size[dim - 1] );

    const std::size_t nwater = in.arraySize( "water" );
    if ( nwater == 0 && !in.has( "water" ) )
        in.error( "water", "missing (at least one [[water]] block with min and max)" );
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
    // block and one on the far wall the front strikes, 5 l0 above the floor; in 3D both on the mid-plane.
    if ( nprobe == 0 && !c.water.empty() && c.l0 > 0.0 )
    {
        const int up = dim - 1;
        Probe floor{ "floor", { 0.0, 0.0, 0.0 } }, wall{ "wall", { 0.0, 0.0, 0.0 } };
        floor.position[0] = 0.5 * ( c.water[0].lo[0] + c.water[0].hi[0] );
        wall.position[0] = c.tank_size[0];
        wall.position[up] = 5.0 * c.l0;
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
            in.error( key, "must lie in [" + std::to_string( lo ) + ", " + std::to_string( hi ) + "] (got " +
                               std::to_string( v ) + ")" );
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
    positive( "method.velocity_radius", c.velocity_radius, "l0" );
    positive( "method.pressure_radius", c.pressure_radius, "l0" );
    within( "method.beta", c.beta, 0.0, 1.0 );
    within( "method.gamma", c.gamma, 0.0, 1.0 );
    within( "method.surface_threshold", c.surface_threshold, 0.0, 1.0 );
    within( "method.collision_distance", c.collision_distance, 0.0, 1.0 );
    within( "method.restitution", c.restitution, 0.0, 1.0 );
    if ( c.compressibility < 0.0 )
        in.error( "method.compressibility", "must not be negative" );
    if ( c.reorder_interval < 0 )
        in.error( "method.reorder_interval", "must not be negative (0: never reorder)" );
    if ( !( c.neighbor_skin >= 0.0 && c.neighbor_skin <= 4.0 ) )
        in.error( "method.neighbor_skin", "must be between 0 and 4 (in units of the spacing)" );
    if ( !( c.cg_tolerance > 0.0 && c.cg_tolerance < 1.0 ) )
        in.error( "solver.tolerance", "must lie in (0, 1)" );
    if ( c.cg_max_iterations < 1 )
        in.error( "solver.max_iterations", "must be at least 1" );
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
    if ( c.dummy_layers < 0 )
        in.error( "tank.dummy_layers", "must not be negative" );
    else if ( c.wall_layers + c.dummy_layers < needed_layers )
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

    if ( !in.errors().empty() )
    {
        std::string all;
        for ( const auto& e : in.errors() )
            all += ( all.empty() ? "" : "\n" ) + e;
        throw CaseError( all );
    }
    return c;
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
    t.insert( "method", toml::table{ { "weight", weightName( c.weight ) },
                                     { "source", sourceName( c.source ) },
                                     { "velocity_radius", c.velocity_radius },
                                     { "pressure_radius", c.pressure_radius },
                                     { "beta", c.beta },
                                     { "gamma", c.gamma },
                                     { "surface_threshold", c.surface_threshold },
                                     { "clamp_negative_pressure", c.clamp_negative_pressure },
                                     { "compressibility", withUnit( c.compressibility, "1/Pa" ) },
                                     { "collision", c.collision },
                                     { "collision_distance", c.collision_distance },
                                     { "restitution", c.restitution },
                                     { "reorder_interval", c.reorder_interval },
                                     { "neighbor_skin", c.neighbor_skin } } );
    t.insert( "solver", toml::table{ { "tolerance", c.cg_tolerance },
                                     { "max_iterations", c.cg_max_iterations },
                                     { "max_unconverged_steps", c.max_unconverged_steps },
                                     { "method", c.pressure_solver == PressureSolver::ScaledCG ? "scg" : "amg-pcg" },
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
                                   { "headroom", withUnit( c.domain_top, "m" ) } } );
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
    std::ostringstream os;
    os << "# kmps resolved case: every value the run used, in SI units\n" << t << "\n";
    return os.str();
}

} // namespace kmps
