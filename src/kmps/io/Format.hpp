#pragma once
// Numbers printed back to the user: the shortest text that reads back as the same double (1e-06, not
// 9.9999999999999995e-07), as std::to_chars gives it; also in case.resolved.toml.
#include <charconv>
#include <string>

namespace kmps
{

inline std::string shortest( const double value )
{
    char buf[32]; // the longest shortest form, "-2.2250738585072014e-308", has 24 characters
    const auto result = std::to_chars( buf, buf + sizeof buf, value );
    return std::string( buf, result.ptr );
}

// "<number> <unit>", the form of every dimensional value in a case file.
inline std::string withUnit( const double value, const char* unit ) { return shortest( value ) + " " + unit; }

} // namespace kmps
