// report/html.hpp - one self-contained HTML report (inline SVG, no scripts, no network) and a CSV file per figure.
// Plain data in, text out: the diagnosis report (diagnosis_report.hpp) fills these structures; the commands write
// the files (report_files) atomically. Every SVG is sized from its own text (labels, ticks, titles), so no label falls
// outside it, and scales down with the page (max-width 100 %) instead of being cut.
#pragma once
#include <filesystem>
#include <limits>
#include <string>
#include <variant>
#include <vector>

namespace stiffscope::report {

// A grid of values, drawn as coloured cells with the value written in each (e.g. a plane of the compliance map).
struct Heatmap {
  std::string title;
  std::string x_label, y_label;  // axis titles
  std::vector<std::string> x_ticks, y_ticks;  // one per column / row (row 0 drawn at the bottom)
  std::vector<std::vector<double>> values;    // values[row][column]; NaN = no data (drawn grey, "n/a")
  std::string unit;
  bool diverging = false;  // symmetric blue-white-red scale around 0 (errors), else a sequential scale
  double vmin = 0, vmax = 0;  // colour range; vmin == vmax: from the data (panels compared should share one)
  int digits = 3;             // significant digits written in the cells
  int decimals = -1;          // >= 0: fixed decimals instead (e.g. shares 0.00-1.00)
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

// Horizontal bars with a label each (e.g. the closest candidate pairs and their principal cosine).
struct BarChart {
  std::string title, value_label;
  std::vector<std::string> labels;
  std::vector<double> values;
  double vmin = 0, vmax = 1;           // axis range
  double mark = std::numeric_limits<double>::quiet_NaN();  // a vertical reference line (e.g. 0.999), NaN: none
  std::string mark_label;
};

struct Table {
  std::string title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

struct Paragraph {
  std::string text;
  std::string css_class;  // "verdict", "warning", "note" or empty
};

struct List {
  std::string title;
  std::vector<std::string> items;
  std::string css_class;
};

// Figures that belong on one line (e.g. the four panels of one plane), wrapped only where the page is narrower.
struct Row {
  std::vector<Heatmap> panels;
};

using Item = std::variant<Heatmap, LinePlot, BarChart, Table, Paragraph, List, Row>;

struct ReportSection {
  std::string heading;
  std::vector<Item> items;
  std::string id;  // anchor ("verdict", "where", ...); empty: none
};

struct Report {
  std::string title;
  std::vector<std::string> summary;  // lines shown at the top (the verdict in short)
  std::vector<ReportSection> sections;
};

// The HTML document.
std::string render_html(const Report& r);

// A number as a person reads it: rounded to at most `digits` significant digits and never in exponent notation
// (0.000847, 3440, 12.5; not 8.47e-04 or 3.44e+03); "-" when not finite. The report's tables and figures use it.
std::string shown_number(double v, int digits = 3);

// CSV text of every figure and table, named fig_NN_<slug>.csv in document order.
std::vector<std::pair<std::string, std::string>> figure_csvs(const Report& r);

// Every file of the report: `html_path` and, next to it, <stem>_figures/fig_NN_<slug>.csv (the caller writes them,
// atomically, after creating the figures folder).
std::vector<std::pair<std::filesystem::path, std::string>> report_files(const Report& r, const std::filesystem::path& html_path);
std::filesystem::path figures_folder(const std::filesystem::path& html_path);
// Writes report_files: creates the figures folder beside `html_path` (only that folder: a missing parent is an error),
// then every CSV and the HTML, each atomically. Throws std::runtime_error, one sentence naming the path.
void write_report(const Report& r, const std::filesystem::path& html_path);

// The width in px this renderer allows for a text of n characters at the given font size (a generous sans-serif
// average, so that sizes computed from it hold in a browser).
double text_width_px(const std::string& text, double font_px);

}  // namespace stiffscope::report
