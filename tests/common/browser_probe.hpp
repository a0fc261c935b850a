// tests/common/browser_probe.hpp - a report page in headless Chromium (Debian's chromium): a copy of the page gets a
// measuring script (the report itself holds no script) that records, in the DOM Chromium dumps, where the verdict
// lies, every SVG text's box against its SVG's box, each figure's drawn content, each section's content (figures,
// table rows, text) and the page's width. check_in_browser renders at 900 and 1600 px and holds the rules: the
// verdict in the first screen, no label outside its SVG, every figure drawing something, no horizontal scroll.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace stiffscope_test {

namespace browser_fs = std::filesystem;
using nlohmann::json;

inline const char* kProbe = R"(<script>
(function () {
  const out = {width: innerWidth, height: innerHeight, scroll_width: document.documentElement.scrollWidth, svgs: 0,
               clipped: [], empty: [], verdict_top: null, verdict_bottom: null};
  const v = document.querySelector('p.verdict');
  if (v) { const r = v.getBoundingClientRect(); out.verdict_top = r.top + scrollY; out.verdict_bottom = r.bottom + scrollY; }
  for (const svg of document.querySelectorAll('svg')) {
    out.svgs++;
    const s = svg.getBoundingClientRect();
    const title = (svg.querySelector('text.title') || {textContent: '(untitled)'}).textContent;
    if (s.width < 10 || s.height < 10 || svg.querySelectorAll('rect.cell, rect.bar, polyline, circle.point').length === 0)
      out.empty.push(title);
    for (const t of svg.querySelectorAll('text')) {
      const b = t.getBoundingClientRect();
      if (b.width === 0) continue;
      if (b.left < s.left - 1 || b.right > s.right + 1 || b.top < s.top - 1 || b.bottom > s.bottom + 1)
        out.clipped.push(title + ': "' + t.textContent + '" ' + Math.round(b.left - s.left) + '..' + Math.round(b.right - s.left) +
                         ' of ' + Math.round(s.width));
    }
  }
  out.sections = [];
  for (const h of document.querySelectorAll('h2')) {
    const figs = h.nextElementSibling;
    const sec = {id: h.id || '', heading: h.textContent, svgs: 0, table_rows: 0, text: 0};
    if (figs) {
      sec.svgs = figs.querySelectorAll('svg').length;
      sec.table_rows = figs.querySelectorAll('tr').length;
      sec.text = figs.textContent.trim().length;
    }
    out.sections.push(sec);
  }
  const pre = document.createElement('pre');
  pre.id = 'stiffscope-probe';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
})();
</script>)";

// Renders `html` at width x 900 px and returns the probe's findings.
inline json render_in_browser(const std::string& html, const std::string& name, int width) {
  const browser_fs::path dir = browser_fs::temp_directory_path() / ("stiffscope_browser_" + name + "_" + std::to_string(width));
  browser_fs::remove_all(dir);
  browser_fs::create_directories(dir / "profile");
  std::string probed = html;
  const size_t end = probed.rfind("</body>");
  probed.insert(end == std::string::npos ? probed.size() : end, kProbe);
  std::ofstream(dir / "page.html") << probed;
  const std::string cmd = "timeout 120 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
                          "--disable-background-networking --disable-component-update --disable-sync --hide-scrollbars "
                          "--user-data-dir=" + (dir / "profile").string() + " --window-size=" + std::to_string(width) +
                          ",900 --dump-dom file://" + (dir / "page.html").string() + " >" + (dir / "dom.html").string() + " 2>" +
                          (dir / "chromium.log").string();
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << "chromium failed; see " << (dir / "chromium.log");
  std::ifstream in(dir / "dom.html");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string dom = ss.str();
  const size_t a = dom.find("<pre id=\"stiffscope-probe\">");
  if (a == std::string::npos) {
    ADD_FAILURE() << "no probe output in " << (dir / "dom.html");
    return json::object();
  }
  const size_t b = dom.find("</pre>", a);
  std::string text = dom.substr(a + 27, b - a - 27);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"&quot;", "\""}, {"&lt;", "<"}, {"&gt;", ">"}, {"&amp;", "&"}}) {
    for (size_t p = text.find(from); p != std::string::npos; p = text.find(from, p + to.size())) text.replace(p, from.size(), to);
  }
  return json::parse(text);
}

inline json check_in_browser(const std::string& html, const std::string& name) {
  json last;
  for (int width : {900, 1600}) {
    const json r = render_in_browser(html, name, width);
    if (!r.contains("svgs")) {
      ADD_FAILURE() << name << " " << width << ": no probe output";
      return json::object();
    }
    EXPECT_EQ(r["width"].get<int>(), width);
    EXPECT_FALSE(r["verdict_top"].is_null()) << name;
    if (!r["verdict_bottom"].is_null()) EXPECT_LT(r["verdict_bottom"].get<double>(), 900) << name << " at " << width << " px: the verdict is not in the first screen";
    EXPECT_GT(r["svgs"].get<int>(), 3) << name;
    EXPECT_TRUE(r["clipped"].empty()) << name << " at " << width << " px: " << r["clipped"].dump(1);
    EXPECT_TRUE(r["empty"].empty()) << name << " at " << width << " px: " << r["empty"].dump(1);
    EXPECT_LE(r["scroll_width"].get<int>(), width) << name << " at " << width << " px needs a horizontal scroll";
    last = r;
  }
  return last;
}

}  // namespace stiffscope_test
