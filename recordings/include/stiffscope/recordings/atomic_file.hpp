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

// write_file_atomically, made durable: the temporary file is fsync'ed before the rename and the folder after it,
// so that once this returns the new contents survive a crash or a power cut. No "-".
void write_file_durably(const std::filesystem::path& path, std::string_view contents);

// Creates `path` (which must not exist) with `contents` and fsyncs it; no rename (for files inside a folder that is
// itself renamed into place once complete). Throws std::runtime_error naming the path on failure.
void write_new_file_synced(const std::filesystem::path& path, std::string_view contents);

// fsync of a folder: makes the creation, renaming and removal of its entries durable.
void sync_folder(const std::filesystem::path& dir);

// Reads a whole text file; throws std::runtime_error naming the path if it cannot be read.
std::string read_text_file(const std::filesystem::path& path);

// Whether `path` (which need not exist) is `folder` or lies inside it, symbolic links of the existing part resolved
// (so that an output can be refused inside a recorded session, however it is spelled).
bool path_is_within(const std::filesystem::path& path, const std::filesystem::path& folder);

}  // namespace stiffscope::recordings
