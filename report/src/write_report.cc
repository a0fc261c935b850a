// report/src/write_report.cc - a report's files on disk (html.hpp write_report).
#include <stdexcept>

#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/report/html.hpp"

namespace stiffscope::report {

void write_report(const Report& r, const std::filesystem::path& html_path) {
  const std::filesystem::path dir = figures_folder(html_path);
  std::error_code ec;
  const std::filesystem::path parent = dir.parent_path().empty() ? std::filesystem::path(".") : dir.parent_path();
  if (!std::filesystem::is_directory(parent, ec))
    throw std::runtime_error("cannot write " + html_path.string() + ": folder " + parent.string() + " does not exist");
  std::filesystem::create_directory(dir, ec);
  if (ec) throw std::runtime_error("cannot write the report's figures to " + dir.string() + ": " + ec.message());
  for (const auto& [path, text] : report_files(r, html_path)) recordings::write_file_atomically(path, text);
}

}  // namespace stiffscope::report
