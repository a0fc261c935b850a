// report/html.cc - the HTML/SVG renderer and the CSV of every figure (html.hpp).
#include "stiffscope/report/html.hpp"
#include "stiffscope/core/text.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace stiffscope::report {

namespace {

constexpr double kFont = 11, kTitleFont = 13;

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


}  // namespace

std::string shown_number(double v, int digits) { return core::rounded(v, digits); }

namespace {

int width_of(const std::string& t, double font) { return static_cast<int>(std::ceil(text_width_px(t, font))); }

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

std::string svg_open(const std::string& cls, int w, int h) {
  std::ostringstream s;
  s << "<svg class=\"plot " << cls << "\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
    << "\" viewBox=\"0 0 " << w << " " << h << "\">";
  return s.str();
}

std::string cell_text(double v, const Heatmap& h) {
  if (!std::isfinite(v)) return "n/a";
  if (h.decimals < 0) return shown_number(v, std::min(h.digits, 3));
  return core::fixed(v, h.decimals);
}

std::string svg_heatmap(const Heatmap& h) {
  const int rows = static_cast<int>(h.values.size());
  const int cols = rows ? static_cast<int>(h.values[0].size()) : 0;
  const auto [lo, hi] = range_of(h);
  int cell_w = 0, ytick = 0, xtick = 0;
  for (const auto& row : h.values)
    for (double v : row) cell_w = std::max(cell_w, width_of(cell_text(v, h), kFont));
  for (const auto& t : h.y_ticks) ytick = std::max(ytick, width_of(t, kFont));
  for (const auto& t : h.x_ticks) xtick = std::max(xtick, width_of(t, kFont));
  const int cw = std::max({56, cell_w + 10, xtick + 8}), ch = 32;
  const int left = 22 + ytick + 8, top = 28;
  const std::string bar_hi = shown_number(hi), bar_lo = shown_number(lo);
  const int bar = 16 + 14 + 6 + std::max({width_of(bar_hi, kFont), width_of(bar_lo, kFont), width_of(h.unit, kFont) - 14});
  const int grid_w = cols * cw, grid_h = std::max(rows * ch, 64);
  const int w = std::max({left + grid_w + bar + 4, 8 + width_of(h.title, kTitleFont) + 4, left + width_of(h.x_label, kFont) + 4});
  const int ht = top + grid_h + 44;
  std::ostringstream s;
  s << svg_open("heatmap", w, ht);
  s << "<text x=\"8\" y=\"18\" class=\"title\">" << esc(h.title) << "</text>";
  const int gy = top + (grid_h - rows * ch) / 2;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double v = c < static_cast<int>(h.values[r].size()) ? h.values[r][c] : NAN;
      const int x = left + c * cw, y = gy + (rows - 1 - r) * ch;
      const bool ok = std::isfinite(v);
      const double t = ok ? (v - lo) / (hi - lo) : 0;
      s << "<rect class=\"cell\" x=\"" << x << "\" y=\"" << y << "\" width=\"" << cw << "\" height=\"" << ch
        << "\" fill=\"" << (ok ? colour(t, h.diverging) : std::string("#bbbbbb")) << "\" stroke=\"#fff\"/>";
      const bool dark_text = !h.diverging ? t > 0.6 : std::abs(t - 0.5) < 0.3;
      s << "<text x=\"" << x + cw / 2 << "\" y=\"" << y + ch / 2 + 4 << "\" text-anchor=\"middle\" fill=\""
        << (dark_text || !ok ? "#000" : "#fff") << "\">" << cell_text(v, h) << "</text>";
    }
  for (int c = 0; c < cols && c < static_cast<int>(h.x_ticks.size()); ++c)
    s << "<text x=\"" << left + c * cw + cw / 2 << "\" y=\"" << gy + rows * ch + 15 << "\" text-anchor=\"middle\">"
      << esc(h.x_ticks[c]) << "</text>";
  for (int r = 0; r < rows && r < static_cast<int>(h.y_ticks.size()); ++r)
    s << "<text x=\"" << left - 6 << "\" y=\"" << gy + (rows - 1 - r) * ch + ch / 2 + 4 << "\" text-anchor=\"end\">"
      << esc(h.y_ticks[r]) << "</text>";
  s << "<text x=\"" << left << "\" y=\"" << gy + rows * ch + 32 << "\">" << esc(h.x_label) << "</text>";
  s << "<text transform=\"translate(14," << gy + rows * ch / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << esc(h.y_label)
    << "</text>";
  // colour bar
  const int bx = left + grid_w + 16, bh = grid_h;
  for (int i = 0; i < 20; ++i)
    s << "<rect x=\"" << bx << "\" y=\"" << top + bh - (i + 1) * bh / 20.0 << "\" width=\"14\" height=\"" << bh / 20.0 + 0.5
      << "\" fill=\"" << colour((i + 0.5) / 20, h.diverging) << "\"/>";
  s << "<text x=\"" << bx + 20 << "\" y=\"" << top + 10 << "\">" << bar_hi << "</text>";
  s << "<text x=\"" << bx + 20 << "\" y=\"" << top + bh << "\">" << bar_lo << "</text>";
  s << "<text x=\"" << bx << "\" y=\"" << top + bh + 15 << "\">" << esc(h.unit) << "</text>";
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
  int right = 40;
  for (const auto& se : p.series) right = std::max(right, 40 + width_of(se.name, kFont));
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
  int ytick = 0;
  for (double t : nice_ticks(ylo, yhi)) ytick = std::max(ytick, width_of(shown_number(t), kFont));
  const int left = 24 + ytick + 8, top = 30, bottom = 46, pw = 360, ph = 240;
  const int w = std::max(left + pw + 12 + right, 8 + width_of(p.title, kTitleFont) + 4), h = top + ph + bottom;
  auto X = [&](double x) { return left + (x - xlo) / (xhi - xlo) * pw; };
  auto Y = [&](double y) { return top + (yhi - y) / (yhi - ylo) * ph; };
  static const char* palette[6] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"};
  std::ostringstream s;
  s << svg_open("lineplot", w, h);
  s << "<text x=\"8\" y=\"18\" class=\"title\">" << esc(p.title) << "</text>";
  s << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph << "\" fill=\"none\" stroke=\"#444\"/>";
  for (double t : nice_ticks(xlo, xhi))
    s << "<line x1=\"" << X(t) << "\" x2=\"" << X(t) << "\" y1=\"" << top + ph << "\" y2=\"" << top + ph + 4
      << "\" stroke=\"#444\"/><text x=\"" << X(t) << "\" y=\"" << top + ph + 16 << "\" text-anchor=\"middle\">" << shown_number(t) << "</text>";
  for (double t : nice_ticks(ylo, yhi))
    s << "<line x1=\"" << left << "\" x2=\"" << left + pw << "\" y1=\"" << Y(t) << "\" y2=\"" << Y(t)
      << "\" stroke=\"#ddd\"/><text x=\"" << left - 4 << "\" y=\"" << Y(t) + 4 << "\" text-anchor=\"end\">" << shown_number(t) << "</text>";
  if (ylo < 0 && yhi > 0)
    s << "<line x1=\"" << left << "\" x2=\"" << left + pw << "\" y1=\"" << Y(0) << "\" y2=\"" << Y(0) << "\" stroke=\"#888\"/>";
  s << "<text x=\"" << left + pw / 2 << "\" y=\"" << h - 8 << "\" text-anchor=\"middle\">" << esc(p.x_label) << "</text>";
  s << "<text transform=\"translate(14," << top + ph / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << esc(p.y_label) << "</text>";
  for (size_t k = 0; k < p.series.size(); ++k) {
    const auto& se = p.series[k];
    const char* col = palette[k % 6];
    std::ostringstream pts;
    for (size_t i = 0; i < se.x.size() && i < se.y.size(); ++i) {
      if (!std::isfinite(se.x[i]) || !std::isfinite(se.y[i])) continue;
      pts << X(se.x[i]) << "," << Y(se.y[i]) << " ";
      if (i < se.y_err.size() && se.y_err[i] > 0)
        s << "<line x1=\"" << X(se.x[i]) << "\" x2=\"" << X(se.x[i]) << "\" y1=\"" << Y(se.y[i] - se.y_err[i]) << "\" y2=\""
          << Y(se.y[i] + se.y_err[i]) << "\" stroke=\"" << col << "\"/>";
      s << "<circle class=\"point\" cx=\"" << X(se.x[i]) << "\" cy=\"" << Y(se.y[i]) << "\" r=\"3.5\" fill=\"" << col << "\"/>";
    }
    if (!se.points_only)
      s << "<polyline class=\"series\" points=\"" << pts.str() << "\" fill=\"none\" stroke=\"" << col << "\" stroke-width=\"2\"/>";
    s << "<rect x=\"" << left + pw + 12 << "\" y=\"" << top + 8 + 18 * k << "\" width=\"12\" height=\"12\" fill=\"" << col
      << "\"/><text x=\"" << left + pw + 28 << "\" y=\"" << top + 18 + 18 * k << "\">" << esc(se.name) << "</text>";
  }
  s << "</svg>";
  return s.str();
}

std::string svg_barchart(const BarChart& b) {
  int label = 0;
  for (const auto& l : b.labels) label = std::max(label, width_of(l, kFont));
  int value = 0;
  for (double v : b.values) value = std::max(value, width_of(shown_number(v, 6), kFont));
  const int left = 8 + label + 8, top = 30, bar_h = 18, gap = 4, pw = 300;
  const int n = static_cast<int>(b.values.size());
  const int w = std::max({left + pw + 6 + value + 8, 8 + width_of(b.title, kTitleFont) + 4,
                          left + width_of(b.value_label, kFont) + 4});
  const int h = top + n * (bar_h + gap) + 44;
  auto X = [&](double v) { return left + (std::clamp(v, b.vmin, b.vmax) - b.vmin) / (b.vmax - b.vmin) * pw; };
  std::ostringstream s;
  s << svg_open("barchart", w, h);
  s << "<text x=\"8\" y=\"18\" class=\"title\">" << esc(b.title) << "</text>";
  for (int i = 0; i < n; ++i) {
    const int y = top + i * (bar_h + gap);
    s << "<text x=\"" << left - 6 << "\" y=\"" << y + bar_h - 5 << "\" text-anchor=\"end\">" << esc(i < static_cast<int>(b.labels.size()) ? b.labels[i] : "")
      << "</text>";
    s << "<rect class=\"bar\" x=\"" << left << "\" y=\"" << y << "\" width=\"" << std::max(1.0, X(b.values[i]) - left)
      << "\" height=\"" << bar_h << "\" fill=\"#3b528b\"/>";
    s << "<text x=\"" << X(b.values[i]) + 4 << "\" y=\"" << y + bar_h - 5 << "\">" << shown_number(b.values[i], 6) << "</text>";  // principal cosines: the digits that tell them from 1
  }
  const int axis_y = top + n * (bar_h + gap);
  s << "<line x1=\"" << left << "\" x2=\"" << left + pw << "\" y1=\"" << axis_y << "\" y2=\"" << axis_y << "\" stroke=\"#444\"/>";
  s << "<text x=\"" << left << "\" y=\"" << axis_y + 14 << "\">" << shown_number(b.vmin) << "</text>";
  s << "<text x=\"" << left + pw << "\" y=\"" << axis_y + 14 << "\" text-anchor=\"end\">" << shown_number(b.vmax) << "</text>";
  if (std::isfinite(b.mark)) {
    s << "<line x1=\"" << X(b.mark) << "\" x2=\"" << X(b.mark) << "\" y1=\"" << top - 4 << "\" y2=\"" << axis_y << "\" stroke=\"#b2182b\" stroke-dasharray=\"4 3\"/>";
  }
  s << "<text x=\"" << left << "\" y=\"" << axis_y + 32 << "\">" << esc(b.value_label + (b.mark_label.empty() ? "" : " (dashed: " + b.mark_label + ")"))
    << "</text>";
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
    if constexpr (std::is_same_v<std::decay_t<decltype(x)>, Paragraph> || std::is_same_v<std::decay_t<decltype(x)>, Row>) return "";
    else return x.title;
  }, it);
}

bool has_csv(const Item& it) { return !std::holds_alternative<Paragraph>(it) && !std::holds_alternative<List>(it) && !std::holds_alternative<Row>(it); }

std::string to_csv(const Item& it) {
  std::ostringstream s;
  if (const auto* h = std::get_if<Heatmap>(&it)) {
    s << csv_cell(h->y_label + " \\ " + h->x_label);
    for (const auto& x : h->x_ticks) s << "," << csv_cell(x);
    s << "\n";
    for (size_t r = 0; r < h->values.size(); ++r) {
      s << csv_cell(r < h->y_ticks.size() ? h->y_ticks[r] : std::to_string(r));
      for (double v : h->values[r]) s << "," << core::general(v, 10, "");
      s << "\n";
    }
  } else if (const auto* p = std::get_if<LinePlot>(&it)) {
    s << "series," << csv_cell(p->x_label) << "," << csv_cell(p->y_label) << ",error\n";
    for (const auto& se : p->series)
      for (size_t i = 0; i < se.x.size() && i < se.y.size(); ++i)
        s << csv_cell(se.name) << "," << core::general(se.x[i], 10, "") << "," << core::general(se.y[i], 10, "") << ","
          << (i < se.y_err.size() ? core::general(se.y_err[i], 10, "") : "") << "\n";
  } else if (const auto* b = std::get_if<BarChart>(&it)) {
    s << "label," << csv_cell(b->value_label) << "\n";
    for (size_t i = 0; i < b->values.size(); ++i) s << csv_cell(i < b->labels.size() ? b->labels[i] : "") << "," << core::general(b->values[i], 10, "") << "\n";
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

double text_width_px(const std::string& text, double font_px) {
  double w = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if ((c & 0xc0) == 0x80) continue;  // a UTF-8 continuation byte
    // generous per-character widths of a sans-serif (DejaVu Sans is the widest common one)
    const double f = c >= 'A' && c <= 'Z' ? 0.75 : c == 'm' || c == 'w' || c == 'M' || c == 'W' ? 0.9
                     : c == ' ' || c == 'i' || c == 'l' || c == 'j' || c == '.' || c == ',' ? 0.4 : 0.66;
    w += f * font_px;
  }
  return w;
}

std::string render_html(const Report& r) {
  std::ostringstream s;
  s << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\"><title>"
    << esc(r.title) << "</title><style>"
    << "body{font-family:sans-serif;margin:16px;color:#222;max-width:1560px}"
    << "h1{font-size:20px;margin:4px 0 8px}h2{font-size:17px;margin:22px 0 6px;border-bottom:1px solid #ccc}"
    << "svg{font-size:11px;margin:6px 12px 12px 0;background:#fff;max-width:100%;height:auto}"
    << "svg .title{font-size:13px;font-weight:bold}"
    << "table{border-collapse:collapse;margin:8px 12px 16px 0;max-width:100%}td,th{border:1px solid #bbb;padding:3px 8px;"
       "text-align:left;vertical-align:top;overflow-wrap:anywhere}"
    << "caption{font-weight:bold;text-align:left;padding:4px 0}.figs{display:flex;flex-wrap:wrap;align-items:flex-start}"
    << ".figs>div{max-width:100%}.row{flex-basis:100%;display:flex;flex-wrap:wrap}p,ul{max-width:1100px}"
    << ".verdict{font-size:15px;background:#eef4fb;border-left:5px solid #3b528b;padding:8px 12px;flex-basis:100%}"
    << ".warning{background:#fff6e5;border-left:5px solid #e69500;padding:6px 12px}"
    << ".note{color:#444}pre{background:#f4f4f4;padding:8px;white-space:pre-wrap;max-width:1100px}</style></head><body>\n";
  s << "<h1>" << esc(r.title) << "</h1>\n";
  if (!r.summary.empty()) {
    s << "<pre class=\"summary\">";
    for (const auto& l : r.summary) s << esc(l) << "\n";
    s << "</pre>\n";
  }
  for (const auto& sec : r.sections) {
    s << "<h2" << (sec.id.empty() ? "" : " id=\"" + esc(sec.id) + "\"") << ">" << esc(sec.heading) << "</h2>\n<div class=\"figs\">";
    for (const auto& it : sec.items) {
      if (const auto* h = std::get_if<Heatmap>(&it)) s << svg_heatmap(*h);
      else if (const auto* p = std::get_if<LinePlot>(&it)) s << svg_lineplot(*p);
      else if (const auto* b = std::get_if<BarChart>(&it)) s << svg_barchart(*b);
      else if (const auto* t = std::get_if<Table>(&it)) s << "<div>" << html_table(*t) << "</div>";
      else if (const auto* q = std::get_if<Paragraph>(&it))
        s << "<p style=\"flex-basis:100%\"" << (q->css_class.empty() ? "" : " class=\"" + esc(q->css_class) + "\"") << ">"
          << esc(q->text) << "</p>";
      else if (const auto* w = std::get_if<Row>(&it)) {
        s << "<div class=\"row\">";
        for (const auto& h : w->panels) s << svg_heatmap(h);
        s << "</div>";
      } else if (const auto* l = std::get_if<List>(&it)) {
        s << "<div style=\"flex-basis:100%\"" << (l->css_class.empty() ? "" : " class=\"" + esc(l->css_class) + "\"") << ">";
        if (!l->title.empty()) s << "<b>" << esc(l->title) << "</b>";
        s << "<ul>";
        for (const auto& x : l->items) s << "<li>" << esc(x) << "</li>";
        s << "</ul></div>";
      }
      s << "\n";
    }
    s << "</div>\n";
  }
  s << "<p class=\"note\">Every figure and table is also written as CSV in the folder next to this file.</p></body></html>\n";
  return s.str();
}

std::vector<std::pair<std::string, std::string>> figure_csvs(const Report& r) {
  std::vector<std::pair<std::string, std::string>> out;
  int n = 0;
  auto add = [&](const Item& it) {
    char b[16];
    std::snprintf(b, sizeof b, "fig_%02d_", ++n);
    out.emplace_back(b + slug(item_title(it)) + ".csv", to_csv(it));
  };
  for (const auto& sec : r.sections)
    for (const auto& it : sec.items) {
      if (const auto* w = std::get_if<Row>(&it))
        for (const auto& h : w->panels) add(h);
      else if (has_csv(it)) add(it);
    }
  return out;
}

std::filesystem::path figures_folder(const std::filesystem::path& html_path) {
  namespace fs = std::filesystem;
  return (html_path.has_parent_path() ? html_path.parent_path() : fs::path(".")) / (html_path.stem().string() + "_figures");
}

std::vector<std::pair<std::filesystem::path, std::string>> report_files(const Report& r, const std::filesystem::path& html_path) {
  std::vector<std::pair<std::filesystem::path, std::string>> out;
  const auto dir = figures_folder(html_path);
  for (const auto& [name, text] : figure_csvs(r)) out.emplace_back(dir / name, text);
  out.emplace_back(html_path, render_html(r));
  return out;
}

}  // namespace stiffscope::report
