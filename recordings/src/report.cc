#include "stiffscope/recordings/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "stiffscope/recordings/atomic_file.hpp"

namespace stiffscope::recordings {

namespace {

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string num(double v, int digits = 4) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

struct Rgb {
  double r, g, b;
};

Rgb lerp(const Rgb& a, const Rgb& b, double t) { return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t}; }

// Sequential: dark blue -> teal -> yellow (viridis-like stops). Diverging: blue -> white -> red.
std::string colour(double t, bool diverging) {
  t = std::clamp(t, 0.0, 1.0);
  static const Rgb seq[5] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  static const Rgb div[3] = {{33, 102, 172}, {247, 247, 247}, {178, 24, 43}};
  Rgb c;
  if (diverging) {
    c = t < 0.5 ? lerp(div[0], div[1], t * 2) : lerp(div[1], div[2], (t - 0.5) * 2);
  } else {
    const double s = t * 4;
    const int i = std::min(3, static_cast<int>(s));
    c = lerp(seq[i], seq[i + 1], s - i);
  }
  char b[16];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", int(c.r + 0.5), int(c.g + 0.5), int(c.b + 0.5));
  return b;
}

std::pair<double, double> range_of(const Heatmap& h) {
  if (h.vmin != h.vmax) return {h.vmin, h.vmax};
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& row : h.values)
    for (double v : row)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) return {0, 1};
  if (h.diverging) {
    const double m = std::max(std::abs(lo), std::abs(hi));
    return {-m, m > 0 ? m : 1};
  }
  if (hi == lo) hi = lo + 1;
  return {lo, hi};
}

std::string svg_heatmap(const Heatmap& h) {
  const int rows = static_cast<int>(h.values.size());
  const int cols = rows ? static_cast<int>(h.values[0].size()) : 0;
  const int cw = 74, ch = 46, left = 70, top = 30, bottom = 50, bar = 90;
  const int w = std::max(left + cols * cw + bar, left + 7 * static_cast<int>(h.title.size())),
            ht = top + rows * ch + bottom;
  const auto [lo, hi] = range_of(h);
  std::ostringstream s;
  s << "<svg class=\"plot heatmap\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << ht
    << "\" viewBox=\"0 0 " << w << " " << ht << "\">";
  s << "<text x=\"" << left << "\" y=\"18\" class=\"title\">" << esc(h.title) << "</text>";
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double v = c < static_cast<int>(h.values[r].size()) ? h.values[r][c] : NAN;
      const int x = left + c * cw, y = top + (rows - 1 - r) * ch;
      const bool ok = std::isfinite(v);
      const double t = ok ? (v - lo) / (hi - lo) : 0;
      s << "<rect class=\"cell\" x=\"" << x << "\" y=\"" << y << "\" width=\"" << cw << "\" height=\"" << ch
        << "\" fill=\"" << (ok ? colour(t, h.diverging) : std::string("#bbbbbb")) << "\" stroke=\"#fff\"/>";
      const bool dark_text = !h.diverging ? t > 0.6 : std::abs(t - 0.5) < 0.3;
      s << "<text x=\"" << x + cw / 2 << "\" y=\"" << y + ch / 2 + 4 << "\" text-anchor=\"middle\" fill=\""
        << (dark_text ? "#000" : "#fff") << "\">" << (ok ? num(v, 3) : "n/a") << "</text>";
    }
  for (int c = 0; c < cols && c < static_cast<int>(h.x_ticks.size()); ++c)
    s << "<text x=\"" << left + c * cw + cw / 2 << "\" y=\"" << top + rows * ch + 16
      << "\" text-anchor=\"middle\">" << esc(h.x_ticks[c]) << "</text>";
  for (int r = 0; r < rows && r < static_cast<int>(h.y_ticks.size()); ++r)
    s << "<text x=\"" << left - 6 << "\" y=\"" << top + (rows - 1 - r) * ch + ch / 2 + 4
      << "\" text-anchor=\"end\">" << esc(h.y_ticks[r]) << "</text>";
  s << "<text x=\"" << left + cols * cw / 2 << "\" y=\"" << top + rows * ch + 36 << "\" text-anchor=\"middle\">"
    << esc(h.x_label) << "</text>";
  s << "<text transform=\"translate(14," << top + rows * ch / 2 << ") rotate(-90)\" text-anchor=\"middle\">"
    << esc(h.y_label) << "</text>";
  // colour bar
  const int bx = left + cols * cw + 16, bh = std::max(rows * ch, 60);
  for (int i = 0; i < 20; ++i)
    s << "<rect x=\"" << bx << "\" y=\"" << top + bh - (i + 1) * bh / 20.0 << "\" width=\"14\" height=\""
      << bh / 20.0 + 0.5 << "\" fill=\"" << colour((i + 0.5) / 20, h.diverging) << "\"/>";
  s << "<text x=\"" << bx + 18 << "\" y=\"" << top + 10 << "\">" << num(hi, 3) << "</text>";
  s << "<text x=\"" << bx + 18 << "\" y=\"" << top + bh << "\">" << num(lo, 3) << "</text>";
  s << "<text x=\"" << bx << "\" y=\"" << top + bh + 16 << "\">" << esc(h.unit) << "</text>";
  s << "</svg>";
  return s.str();
}

std::vector<double> nice_ticks(double lo, double hi) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = (hi - lo) / 5, mag = std::pow(10, std::floor(std::log10(raw)));
  const double step = raw / mag < 1.5 ? mag : raw / mag < 3 ? 2 * mag : raw / mag < 7 ? 5 * mag : 10 * mag;
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0 : v);
  return t;
}

std::string svg_lineplot(const LinePlot& p) {
  int right = 150;
  for (const auto& se : p.series) right = std::max(right, 40 + 7 * static_cast<int>(se.name.size()));
  const int w = 410 + right, h = 320, left = 64, top = 30, bottom = 46;
  double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
  for (const auto& s : p.series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      const double e = i < s.y_err.size() && std::isfinite(s.y_err[i]) ? s.y_err[i] : 0;
      xlo = std::min(xlo, s.x[i]), xhi = std::max(xhi, s.x[i]);
      ylo = std::min(ylo, s.y[i] - e), yhi = std::max(yhi, s.y[i] + e);
    }
  if (!std::isfinite(xlo)) xlo = 0, xhi = 1, ylo = 0, yhi = 1;
  if (xhi == xlo) xlo -= 1, xhi += 1;
  if (yhi == ylo) ylo -= 1, yhi += 1;
  const double padx = 0.05 * (xhi - xlo), pady = 0.08 * (yhi - ylo);
  xlo -= padx, xhi += padx, ylo -= pady, yhi += pady;
  const double pw = w - left - right, ph = h - top - bottom;
  auto X = [&](double x) { return left + (x - xlo) / (xhi - xlo) * pw; };
  auto Y = [&](double y) { return top + (yhi - y) / (yhi - ylo) * ph; };
  static const char* palette[6] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"};
  std::ostringstream s;
  s << "<svg class=\"plot lineplot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
    << "\" viewBox=\"0 0 " << w << " " << h << "\">";
  s << "<text x=\"" << left << "\" y=\"18\" class=\"title\">" << esc(p.title) << "</text>";
  s << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"none\" stroke=\"#444\"/>";
  for (double t : nice_ticks(xlo, xhi))
    s << "<line x1=\"" << X(t) << "\" x2=\"" << X(t) << "\" y1=\"" << top + ph << "\" y2=\"" << top + ph + 4
      << "\" stroke=\"#444\"/><text x=\"" << X(t) << "\" y=\"" << top + ph + 16 << "\" text-anchor=\"middle\">"
      << num(t) << "</text>";
  for (double t : nice_ticks(ylo, yhi))
    s << "<line x1=\"" << left << "\" x2=\"" << left + pw << "\" y1=\"" << Y(t) << "\" y2=\"" << Y(t)
      << "\" stroke=\"#ddd\"/><text x=\"" << left - 4 << "\" y=\"" << Y(t) + 4 << "\" text-anchor=\"end\">" << num(t)
      << "</text>";
  if (ylo < 0 && yhi > 0)
    s << "<line x1=\"" << left << "\" x2=\"" << left + pw << "\" y1=\"" << Y(0) << "\" y2=\"" << Y(0)
      << "\" stroke=\"#888\"/>";
  s << "<text x=\"" << left + pw / 2 << "\" y=\"" << h - 8 << "\" text-anchor=\"middle\">" << esc(p.x_label) << "</text>";
  s << "<text transform=\"translate(14," << top + ph / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << esc(p.y_label)
    << "</text>";
  for (size_t k = 0; k < p.series.size(); ++k) {
    const auto& se = p.series[k];
    const char* col = palette[k % 6];
    std::ostringstream pts;
    for (size_t i = 0; i < se.x.size() && i < se.y.size(); ++i) {
      if (!std::isfinite(se.x[i]) || !std::isfinite(se.y[i])) continue;
      pts << X(se.x[i]) << "," << Y(se.y[i]) << " ";
      if (i < se.y_err.size() && se.y_err[i] > 0)
        s << "<line x1=\"" << X(se.x[i]) << "\" x2=\"" << X(se.x[i]) << "\" y1=\"" << Y(se.y[i] - se.y_err[i])
          << "\" y2=\"" << Y(se.y[i] + se.y_err[i]) << "\" stroke=\"" << col << "\"/>";
      s << "<circle class=\"point\" cx=\"" << X(se.x[i]) << "\" cy=\"" << Y(se.y[i]) << "\" r=\"3.5\" fill=\"" << col
        << "\"/>";
    }
    if (!se.points_only)
      s << "<polyline class=\"series\" points=\"" << pts.str() << "\" fill=\"none\" stroke=\"" << col
        << "\" stroke-width=\"2\"/>";
    s << "<rect x=\"" << left + pw + 12 << "\" y=\"" << top + 8 + 18 * k << "\" width=\"12\" height=\"12\" fill=\"" << col
      << "\"/><text x=\"" << left + pw + 28 << "\" y=\"" << top + 18 + 18 * k << "\">" << esc(se.name) << "</text>";
  }
  s << "</svg>";
  return s.str();
}

std::string html_table(const Table& t) {
  std::ostringstream s;
  s << "<table><caption>" << esc(t.title) << "</caption><tr>";
  for (const auto& h : t.header) s << "<th>" << esc(h) << "</th>";
  s << "</tr>";
  for (const auto& r : t.rows) {
    s << "<tr>";
    for (const auto& c : r) s << "<td>" << esc(c) << "</td>";
    s << "</tr>";
  }
  s << "</table>";
  return s.str();
}

std::string csv_cell(const std::string& v) {
  if (v.find_first_of(",\"\n") == std::string::npos) return v;
  std::string o = "\"";
  for (char c : v) o += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

std::string slug(const std::string& t) {
  std::string o;
  for (char c : t) {
    if (std::isalnum(static_cast<unsigned char>(c))) o += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    else if (!o.empty() && o.back() != '_') o += '_';
    if (o.size() >= 40) break;
  }
  while (!o.empty() && o.back() == '_') o.pop_back();
  return o.empty() ? "figure" : o;
}

std::string item_title(const Item& it) {
  return std::visit([](const auto& x) -> std::string {
    if constexpr (std::is_same_v<std::decay_t<decltype(x)>, Paragraph>) return "";
    else return x.title;
  }, it);
}

std::string to_csv(const Item& it) {
  std::ostringstream s;
  if (const auto* h = std::get_if<Heatmap>(&it)) {
    s << csv_cell(h->y_label + " \\ " + h->x_label);
    for (const auto& x : h->x_ticks) s << "," << csv_cell(x);
    s << "\n";
    for (size_t r = 0; r < h->values.size(); ++r) {
      s << csv_cell(r < h->y_ticks.size() ? h->y_ticks[r] : std::to_string(r));
      for (double v : h->values[r]) s << "," << num(v, 10);
      s << "\n";
    }
  } else if (const auto* p = std::get_if<LinePlot>(&it)) {
    s << "series," << csv_cell(p->x_label) << "," << csv_cell(p->y_label) << ",error\n";
    for (const auto& se : p->series)
      for (size_t i = 0; i < se.x.size() && i < se.y.size(); ++i)
        s << csv_cell(se.name) << "," << num(se.x[i], 10) << "," << num(se.y[i], 10) << ","
          << (i < se.y_err.size() ? num(se.y_err[i], 10) : "") << "\n";
  } else if (const auto* t = std::get_if<Table>(&it)) {
    for (size_t i = 0; i < t->header.size(); ++i) s << (i ? "," : "") << csv_cell(t->header[i]);
    s << "\n";
    for (const auto& r : t->rows) {
      for (size_t i = 0; i < r.size(); ++i) s << (i ? "," : "") << csv_cell(r[i]);
      s << "\n";
    }
  }
  return s.str();
}

}  // namespace

std::string render_html(const Report& r) {
  std::ostringstream s;
  s << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" << esc(r.title) << "</title><style>"
    << "body{font-family:sans-serif;margin:24px;color:#222;max-width:1400px}"
    << "svg{font-size:11px;margin:6px 12px 12px 0;background:#fff}svg .title{font-size:13px;font-weight:bold}"
    << "table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
    << "caption{font-weight:bold;text-align:left;padding:4px 0}.figs{display:flex;flex-wrap:wrap}"
    << "pre{background:#f4f4f4;padding:8px;white-space:pre-wrap}</style></head><body>\n";
  s << "<h1>" << esc(r.title) << "</h1>\n<pre class=\"summary\">";
  for (const auto& l : r.summary) s << esc(l) << "\n";
  s << "</pre>\n";
  for (const auto& sec : r.sections) {
    s << "<h2>" << esc(sec.heading) << "</h2>\n<div class=\"figs\">";
    for (const auto& it : sec.items) {
      if (const auto* h = std::get_if<Heatmap>(&it)) s << svg_heatmap(*h);
      else if (const auto* p = std::get_if<LinePlot>(&it)) s << svg_lineplot(*p);
      else if (const auto* t = std::get_if<Table>(&it)) s << "<div>" << html_table(*t) << "</div>";
      else if (const auto* q = std::get_if<Paragraph>(&it)) s << "<p style=\"flex-basis:100%\">" << esc(q->text) << "</p>";
      s << "\n";
    }
    s << "</div>\n";
  }
  s << "<p>Every figure and table is also written as CSV in the folder next to this file.</p></body></html>\n";
  return s.str();
}

std::vector<std::pair<std::string, std::string>> figure_csvs(const Report& r) {
  std::vector<std::pair<std::string, std::string>> out;
  int n = 0;
  for (const auto& sec : r.sections)
    for (const auto& it : sec.items) {
      if (std::holds_alternative<Paragraph>(it)) continue;
      char b[16];
      std::snprintf(b, sizeof b, "fig_%02d_", ++n);
      out.emplace_back(b + slug(item_title(it)) + ".csv", to_csv(it));
    }
  return out;
}

void write_report(const Report& r, const std::filesystem::path& html_path) {
  namespace fs = std::filesystem;
  const fs::path dir = (html_path.has_parent_path() ? html_path.parent_path() : fs::path(".")) /
                       (html_path.stem().string() + "_figures");
  std::error_code ec;
  // Only the figure folder itself is created: a missing parent folder is an error, not something to make up.
  if (!fs::is_directory(dir.parent_path().empty() ? fs::path(".") : dir.parent_path(), ec))
    throw std::runtime_error("cannot write " + html_path.string() + ": folder " + dir.parent_path().string() + " does not exist");
  fs::create_directory(dir, ec);
  if (ec) throw std::runtime_error("cannot write the report's figures to " + dir.string() + ": " + ec.message());
  for (const auto& [name, text] : figure_csvs(r)) write_file_atomically(dir / name, text);
  write_file_atomically(html_path, render_html(r));
}

}  // namespace stiffscope::recordings
