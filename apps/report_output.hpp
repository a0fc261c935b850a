// apps/report_output.hpp - writes a report's files (report/html.hpp report_files): the figures folder beside the HTML
// file, then every CSV and the HTML, each atomically.
#pragma once
#include <filesystem>
#include <stdexcept>

#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/report/html.hpp"

namespace stiffscope::app {

inline void write_report(const report::Report& r, const std::filesystem::path& html_path) {
  const std::filesystem::path dir = report::figures_folder(html_path);
  std::error_code ec;
  // Only the figure folder itself is created: a missing parent folder is an error, not something to make up.
  const std::filesystem::path parent = dir.parent_path().empty() ? std::filesystem::path(".") : dir.parent_path();
  if (!std::filesystem::is_directory(parent, ec))
    throw std::runtime_error("cannot write " + html_path.string() + ": folder " + parent.string() + " does not exist");
  std::filesystem::create_directory(dir, ec);
  if (ec) throw std::runtime_error("cannot write the report's figures to " + dir.string() + ": " + ec.message());
  for (const auto& [path, text] : report::report_files(r, html_path)) recordings::write_file_atomically(path, text);
}

}  // namespace stiffscope::app
