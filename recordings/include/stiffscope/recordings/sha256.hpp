// recordings/sha256.hpp - SHA-256 digests (OpenSSL EVP) as lower-case hex, for the checksums of recorded files.
#pragma once
#include <filesystem>
#include <string>
#include <string_view>

namespace stiffscope::recordings {

// The SHA-256 of `bytes`, 64 lower-case hex digits.
std::string sha256_hex(std::string_view bytes);

// The SHA-256 of a file's contents, read in blocks. Throws std::runtime_error naming the file if it cannot be read.
std::string sha256_file(const std::filesystem::path& path);

// True if `s` has the form of a digest: exactly 64 lower-case hex digits.
bool is_sha256_hex(std::string_view s);

}  // namespace stiffscope::recordings
