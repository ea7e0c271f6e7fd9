#include <kmps/Geometry.hpp>

#include <algorithm>
#include <cmath>

namespace kmps
{

Box domainBox( const Case& c )
{
    const double thick = ( c.wall_layers + c.dummy_layers ) * c.l0;
    Box box;
    for ( int d = 0; d < c.dim; ++d )
    {
        box.lo[d] = -thick;
        box.hi[d] = c.tank_size[d] + thick;
    }
    box.hi[c.dim - 1] = c.tank_size[c.dim - 1] + c.domain_top;
    return box;
}

TankWalls tankWalls( const Case& c )
{
    TankWalls w;
    w.dim = c.dim;
    w.size = c.tank_size;
    w.clearance = c.wall_clearance * c.l0;
    w.depth = c.l0;
    w.restitution = c.restitution;
    return w;
}

HostParticles generateParticles( const Case& c )
{
    HostParticles h;
    h.dim = c.dim;
    const int layers = c.wall_layers + c.dummy_layers;
    const int up = c.dim - 1; // the vertical axis: open at the top
    // Lattice index range per axis: cell i spans [i l0, (i+1) l0].
    int lo[3] = { 0, 0, 0 }, hi[3] = { 1, 1, 1 }, inner[3] = { 1, 1, 1 };
    for ( int d = 0; d < c.dim; ++d )
    {
        inner[d] = static_cast<int>( std::floor( c.tank_size[d] / c.l0 + 1.0e-9 ) );
        lo[d] = -layers;
        hi[d] = d == up ? inner[d] : inner[d] + layers;
    }
    auto inWater = [&]( const double* x ) {
        for ( const auto& b : c.water )
        {
            bool inside = true;
            for ( int d = 0; d < c.dim; ++d )
                inside = inside && x[d] > b.lo[d] && x[d] < b.hi[d];
            if ( inside )
                return true;
        }
        return false;
    };
    for ( int k = lo[2]; k < hi[2]; ++k )
        for ( int j = lo[1]; j < hi[1]; ++j )
            for ( int i = lo[0]; i < hi[0]; ++i )
            {
                const int idx[3] = { i, j, k };
                // Layer 0 is inside the tank; layer m >= 1 is the m-th layer out from the inner surface.
                int layer = 0;
                for ( int d = 0; d < c.dim; ++d )
                {
                    if ( idx[d] < 0 )
                        layer = std::max( layer, -idx[d] );
                    else if ( idx[d] >= inner[d] )
                        layer = std::max( layer, idx[d] - inner[d] + 1 );
                }
                double x[3] = { 0.0, 0.0, 0.0 };
                for ( int d = 0; d < c.dim; ++d )
                    x[d] = ( idx[d] + 0.5 ) * c.l0;
                int type;
                if ( layer == 0 )
                {
                    if ( !inWater( x ) )
                        continue;
                    type = Fluid;
                }
                else
                    type = layer <= c.wall_layers ? Wall : Dummy;
                h.x.insert( h.x.end(), x, x + 3 );
                h.type.push_back( type );
                h.id.push_back( static_cast<std::int64_t>( h.id.size() ) );
            }
    h.u.assign( h.x.size(), 0.0 );
    h.p.assign( h.type.size(), 0.0 );
    h.density.assign( h.type.size(), 0.0 );
    return h;
}

} // namespace kmps
