// osteon: content hashes for provenance (which exact bytes a result came from).
#pragma once

#include <string>
#include <string_view>

namespace osteon {

/// SHA-256 (FIPS 180-4) of `bytes` as 64 lowercase hex digits (OpenSSL libcrypto).
std::string sha256_hex(std::string_view bytes);
/// SHA-256 of a file's bytes, streamed; throws FileError if it cannot be read.
std::string sha256_file_hex(const std::string& path);

}  // namespace osteon
