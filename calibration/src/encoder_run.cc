#include "stiffscope/calibration/encoder_run.hpp"

#include <Eigen/Cholesky>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "stiffscope/core/text.hpp"

namespace stiffscope::calibration {

namespace {

constexpr const char* kFormat = "stiffscope-encoder-run-1";
// Columns in the order the writer uses; time_s is optional, the rest are required.
const std::vector<std::string> kColumns = {"role",       "c1",         "c2",         "c3",         "x_mm",
                                           "y_mm",       "z_mm",       "cov_xx_mm2", "cov_xy_mm2", "cov_xz_mm2",
                                           "cov_yy_mm2", "cov_yz_mm2", "cov_zz_mm2", "time_s"};

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  std::stringstream ss(line);
  while (std::getline(ss, cur, ',')) out.push_back(trim(cur));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

std::string shown(const std::string& v) { return core::quoted(v, 40, false); }

}  // namespace

std::string RunRole::name() const {
  switch (kind) {
    case Kind::Sweep: return "sweep";
    case Kind::Check: return "check";
    case Kind::Mid: return "mid";
    case Kind::Limit: return "u" + std::to_string(axis + 1) + (sign > 0 ? "+" : "-");
  }
  return "?";
}

std::optional<RunRole> RunRole::parse(const std::string& t) {
  if (t == "sweep" || t.empty()) return RunRole{};
  if (t == "check") return RunRole{Kind::Check, 0, 0};
  if (t == "mid") return RunRole{Kind::Mid, 0, 0};
  if (t.size() == 3 && t[0] == 'u' && t[1] >= '1' && t[1] <= '3' && (t[2] == '+' || t[2] == '-'))
    return RunRole{Kind::Limit, t[1] - '1', t[2] == '+' ? 1 : -1};
  return std::nullopt;
}

EncoderRun parse_encoder_run(const std::string& text, const std::string& source) {
  EncoderRun run;
  run.source = source;
  auto fail = [&](int line, const std::string& what) -> void {
    throw std::runtime_error("run file " + source + (line > 0 ? " line " + std::to_string(line) : std::string()) + ": " +
                             what + ".");
  };
  std::stringstream in(text);
  std::string line;
  int no = 0;
  bool format_seen = false;
  std::map<std::string, size_t> col;  // column name -> index
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++no;
    const std::string t = trim(line);
    if (t.empty()) continue;
    if (t[0] == '#') {
      const std::string body = trim(t.substr(1));
      if (body.rfind("format:", 0) == 0) {
        const std::string f = trim(body.substr(7));
        if (f != kFormat) fail(no, "the format is '" + shown(f) + "', not " + kFormat);
        format_seen = true;
      } else if (body.rfind("note:", 0) == 0) {
        run.note = trim(body.substr(5));
      }
      continue;
    }
    if (!format_seen) fail(no, std::string("the file must start with the line '# format: ") + kFormat + "'");
    if (header.empty()) {
      header = split_csv(t);
      for (size_t i = 0; i < header.size(); ++i) {
        const std::string& h = header[i];
        bool known = false;
        for (const auto& k : kColumns) known = known || k == h;
        if (!known) {
          std::string hint;
          if (h == "x_m" || h == "y_m" || h == "z_m" || h == "x" || h == "y" || h == "z")
            hint = " (positions are in mm: x_mm, y_mm, z_mm)";
          else if (h.rfind("cov_", 0) == 0)
            hint = " (the covariance is in mm^2: cov_xx_mm2 ...)";
          fail(no, "column '" + shown(h) + "' is not a column of the format" + hint);
        }
        if (col.count(h)) fail(no, "column '" + shown(h) + "' appears twice");
        col[h] = i;
      }
      for (const auto& k : kColumns)
        if (k != "time_s" && !col.count(k)) fail(no, "column '" + k + "' is missing from the header");
      continue;
    }
    const std::vector<std::string> f = split_csv(t);
    if (f.size() != header.size())
      fail(no, "has " + std::to_string(f.size()) + " fields, the header has " + std::to_string(header.size()));
    auto num = [&](const std::string& name) {
      const std::string& s = f[col.at(name)];
      double v = 0;
      const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
      if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size())
        fail(no, "column " + name + ": '" + shown(s) + "' is not a number");
      if (!std::isfinite(v)) fail(no, "column " + name + ": '" + shown(s) + "' is not finite");
      return v;
    };
    RunRow r;
    r.line = no;
    const auto role = RunRole::parse(f[col.at("role")]);
    if (!role) fail(no, "column role: '" + shown(f[col.at("role")]) + "' is not sweep, check, mid or u1+ .. u3-");
    r.role = *role;
    r.counts = {num("c1"), num("c2"), num("c3")};
    r.p_rig_m = Eigen::Vector3d(num("x_mm"), num("y_mm"), num("z_mm")) * 1e-3;
    if (r.p_rig_m.norm() > 20.0) fail(no, "the position is more than 20 m from the rig (the unit is mm)");
    const double xx = num("cov_xx_mm2"), xy = num("cov_xy_mm2"), xz = num("cov_xz_mm2"), yy = num("cov_yy_mm2"),
                 yz = num("cov_yz_mm2"), zz = num("cov_zz_mm2");
    r.cov_m2 << xx, xy, xz, xy, yy, yz, xz, yz, zz;
    r.cov_m2 *= 1e-6;
    Eigen::LLT<Eigen::Matrix3d> llt(r.cov_m2 * 1e6);
    if (llt.info() != Eigen::Success || !(xx > 0 && yy > 0 && zz > 0))
      fail(no, "the covariance (cov_xx_mm2 .. cov_zz_mm2) is not positive definite");
    if (r.cov_m2.trace() > 1e-4) fail(no, "the covariance is more than 100 mm^2 (the unit is mm^2)");
    if (col.count("time_s")) r.time_s = num("time_s");
    run.rows.push_back(r);
  }
  if (!format_seen) fail(0, std::string("the file must start with the line '# format: ") + kFormat + "'");
  if (header.empty()) fail(0, "there is no header line");
  if (run.rows.empty()) fail(0, "there are no rows after the header");
  return run;
}

EncoderRun load_encoder_run(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error("run file " + path.string() + " is a folder, not a file.");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("run file " + path.string() + " cannot be read (missing or not readable).");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_encoder_run(ss.str(), path.string());
}

std::string encoder_run_to_csv(const EncoderRun& run) {
  std::ostringstream o;
  o << "# format: " << kFormat << "\n";
  if (!run.note.empty()) o << "# note: " << run.note << "\n";
  o << "# counts: encoder counts c1 c2 c3 (Quanser Q8, 4096 per turn nominal); x_mm y_mm z_mm: the plate origin in the "
       "rig frame (camera 0), with its covariance in mm^2\n";
  bool time = false;
  for (const auto& r : run.rows) time = time || r.time_s.has_value();
  for (size_t i = 0; i < kColumns.size(); ++i) {
    if (kColumns[i] == "time_s" && !time) continue;
    o << (i ? "," : "") << kColumns[i];
  }
  o << "\n";
  for (const auto& r : run.rows) {
    const Eigen::Matrix3d c = r.cov_m2 * 1e6;
    o << r.role.name() << "," << core::exact(r.counts[0]) << "," << core::exact(r.counts[1]) << "," << core::exact(r.counts[2]) << ","
      << core::exact(r.p_rig_m[0] * 1e3) << "," << core::exact(r.p_rig_m[1] * 1e3) << "," << core::exact(r.p_rig_m[2] * 1e3) << ","
      << core::exact(c(0, 0)) << "," << core::exact(c(0, 1)) << "," << core::exact(c(0, 2)) << "," << core::exact(c(1, 1)) << "," << core::exact(c(1, 2)) << ","
      << core::exact(c(2, 2));
    if (time) o << "," << (r.time_s ? core::exact(*r.time_s) : std::string("0"));
    o << "\n";
  }
  return o.str();
}

}  // namespace stiffscope::calibration
