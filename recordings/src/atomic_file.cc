#include "stiffscope/recordings/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace stiffscope::recordings {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const fs::path& path, const std::string& why) {
  throw std::runtime_error("cannot write " + path.string() + ": " + why);
}

fs::path folder_of(const fs::path& path) { return path.has_parent_path() ? path.parent_path() : fs::path("."); }

// Writes all of `contents` to a new file (O_EXCL), optionally fsync'ed. Removes the file again on failure.
void write_new(const fs::path& path, std::string_view contents, bool sync, const fs::path& named) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) fail(named, errno == EEXIST ? "the file already exists" : std::strerror(errno));
  size_t done = 0;
  bool ok = true;
  int err = 0;
  while (ok && done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) ok = false, err = errno;
    else done += static_cast<size_t>(n);
  }
  if (ok && sync && ::fsync(fd) != 0) ok = false, err = errno;
  if (::close(fd) != 0 && ok) ok = false, err = errno;
  if (!ok) {
    ::unlink(path.c_str());
    fail(named, std::string("the disk refused the data (") + std::strerror(err) + ")");
  }
}

void replace_atomically(const fs::path& path, std::string_view contents, bool sync) {
  const fs::path dir = folder_of(path);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) fail(path, "folder " + dir.string() + " does not exist");
  if (fs::is_directory(path, ec)) fail(path, "it is a folder");
  std::random_device rd;
  std::string name = ".";
  name += path.filename().string();
  name += ".tmp" + std::to_string(rd());
  const fs::path tmp = dir / name;
  write_new(tmp, contents, sync, path);
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    fail(path, ec.message());
  }
  if (sync) sync_folder(dir);
}

}  // namespace

void write_file_atomically(const fs::path& path, std::string_view contents) {
  if (path == "-") {
    std::cout << contents;
    std::cout.flush();
    return;
  }
  replace_atomically(path, contents, false);
}

void write_file_durably(const fs::path& path, std::string_view contents) { replace_atomically(path, contents, true); }

void write_new_file_synced(const fs::path& path, std::string_view contents) { write_new(path, contents, true, path); }

void sync_folder(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error("cannot sync folder " + dir.string() + ": " + std::strerror(errno));
  const int r = ::fsync(fd), err = errno;
  ::close(fd);
  if (r != 0) throw std::runtime_error("cannot sync folder " + dir.string() + ": " + std::strerror(err));
}

std::string read_text_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw std::runtime_error("cannot read " + path.string() + ": no such readable file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string() + ": no such readable file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::runtime_error("cannot read " + path.string() + ": the read failed");
  return ss.str();
}

}  // namespace stiffscope::recordings
