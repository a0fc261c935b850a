// recordings/report.hpp - one self-contained HTML report (inline SVG, no scripts, no network) and a CSV file per
// figure. Plain data in, text out: the diagnosis (analysis) and the commands (apps) fill these structures.
#pragma once
#include <filesystem>
#include <string>
#include <variant>
#include <vector>

namespace stiffscope::recordings {

// A grid of values, drawn as coloured cells with the value written in each (e.g. a plane of the compliance map).
struct Heatmap {
  std::string title;
  std::string x_label, y_label;  // axis titles
  std::vector<std::string> x_ticks, y_ticks;  // one per column / row (row 0 drawn at the bottom)
  std::vector<std::vector<double>> values;    // values[row][column]; NaN = no data (drawn grey)
  std::string unit;
  bool diverging = false;  // symmetric blue-white-red scale around 0 (errors), else a sequential scale
  double vmin = 0, vmax = 0;  // colour range; vmin == vmax: from the data
};

// Lines and points (e.g. residual against load).
struct LinePlot {
  std::string title, x_label, y_label;
  struct Series {
    std::string name;
    std::vector<double> x, y;
    std::vector<double> y_err;  // optional error bars, same length as y
    bool points_only = false;
  };
  std::vector<Series> series;
};

struct Table {
  std::string title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

struct Paragraph {
  std::string text;
};

using Item = std::variant<Heatmap, LinePlot, Table, Paragraph>;

struct ReportSection {
  std::string heading;
  std::vector<Item> items;
};

struct Report {
  std::string title;
  std::vector<std::string> summary;  // lines shown at the top
  std::vector<ReportSection> sections;
};

// The HTML document.
std::string render_html(const Report& r);

// CSV text of every figure and table, named fig_NN_<slug>.csv in document order.
std::vector<std::pair<std::string, std::string>> figure_csvs(const Report& r);

// Writes `html_path` and, next to it, the folder <stem>_figures/ with the CSV files; every file is written
// atomically. Throws std::runtime_error naming the path on failure.
void write_report(const Report& r, const std::filesystem::path& html_path);

}  // namespace stiffscope::recordings
