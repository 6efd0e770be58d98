/// @file
/// SHA-256 of a byte string (FIPS 180-4), for the provenance of sensor files.
#pragma once

#include <string>
#include <string_view>

namespace kincal {

/// The SHA-256 digest of `bytes` as 64 lower-case hex digits.
std::string sha256Hex(std::string_view bytes);

}  // namespace kincal
