// recordings: on-disk formats of sessions and results, written atomically (nothing lost or half-written).
#pragma once
#include <filesystem>
#include <string>
#include <string_view>

namespace stiffscope::recordings {

// Writes `contents` to `path` through a temporary file in the same folder and an atomic rename,
// so a reader never sees a half-written file and an existing file is replaced only on success.
// "-" writes to standard output. Throws std::runtime_error naming the path on failure.
void write_file_atomically(const std::filesystem::path& path, std::string_view contents);

// Reads a whole text file; throws std::runtime_error naming the path if it cannot be read.
std::string read_text_file(const std::filesystem::path& path);

}  // namespace stiffscope::recordings
