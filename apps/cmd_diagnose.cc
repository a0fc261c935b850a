// stiffscope diagnose: where / which / how far for a measured campaign (analysis/diagnosis.hpp).
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "command.hpp"
#include "diagnosis_report.hpp"
#include "options.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string measured, device, json_out, report_out, joints = "thesis";
  ModelKind model = ModelKind::Vjm;
  std::vector<int> candidates;  // empty: the whole library
  std::string thesis_csv, device_out;
  std::optional<double> sigma_mm;  // --thesis-extremes only; not given: 0.05 mm
  int max_effects = 3;
  bool no_cv = false, no_design = false;
  double whiteness_alpha = 0.01;
};

// A number cell of the thesis CSV (plain decimal notation; std::stod would take "nan" or "12abc").
double csv_number(const std::string& cell, const std::string& path, int row, const std::string& column) {
  char* end = nullptr;
  const bool plain = !cell.empty() && cell.find_first_not_of("0123456789+-.eE") == std::string::npos;
  const double v = plain ? std::strtod(cell.c_str(), &end) : NAN;
  if (!plain || end != cell.c_str() + cell.size() || !std::isfinite(v))
    throw stiffscope::app::RunError(path + ": row " + std::to_string(row) + " column '" + column + "' holds '" + cell +
                                    "', not a finite number");
  return v;
}

// The thesis's measured extremes (../shared/data/thesis/measured_extremes.csv) as a campaign: only the rows at
// measured nodes (on_grid = yes), and only the component along the load is known; the two other axes are entered as
// not measured (Measurement::unknown_axis). The along-load sigma is assumed (--sigma-mm).
Campaign thesis_campaign(const std::string& path, double sigma_mm, const DeviceModel& m) {
  const std::string text = stiffscope::recordings::read_text_file(path);
  if (text.find('\0') != std::string::npos) throw stiffscope::app::RunError(path + ": is not a text (CSV) file");
  std::istringstream in(text);
  std::string line;
  std::vector<std::string> header;
  Campaign c;
  c.source = path;
  int row = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (header.empty()) {
      header = f;
      continue;
    }
    ++row;
    // every row has every column (a trailing empty cell leaves no field): a shorter row is a cut or broken file
    const size_t cells = f.size() + (line.back() == ',' ? 1 : 0);
    if (cells != header.size())
      throw stiffscope::app::RunError(path + ": row " + std::to_string(row) + " has " + std::to_string(cells) + " of the " +
                                      std::to_string(header.size()) + " columns (is the file cut short?)");
    auto col = [&](const std::string& name) -> std::string {
      for (size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return i < f.size() ? f[i] : "";
      throw stiffscope::app::RunError(path + ": column '" + name + "' is missing (is this the thesis's measured_extremes.csv?)");
    };
    if (col("on_grid") != "yes") continue;
    Measurement x;
    x.node_m = Vec3(csv_number(col("u1_mm"), path, row, "u1_mm"), csv_number(col("u2_mm"), path, row, "u2_mm"),
                    csv_number(col("u3_mm"), path, row, "u3_mm")) * 1e-3;
    x.direction = col("load_dir");
    std::pair<int, double> axis_sign;
    try {
      axis_sign = parse_direction(x.direction);
    } catch (const std::invalid_argument& e) {
      throw stiffscope::app::RunError(path + ": row " + std::to_string(row) + " column 'load_dir': " + e.what());
    }
    const auto [axis, sign] = axis_sign;
    x.load_level_n = m.default_force_n;
    x.load_n = Vec3::Zero();
    x.load_n[axis] = sign * x.load_level_n;
    x.displacement_m = Vec3::Zero();
    x.displacement_m[axis] = csv_number(col("displacement_mm"), path, row, "displacement_mm") * 1e-3;
    x.set_translation_covariance(Mat3::Identity() * sigma_mm * sigma_mm * 1e-6);  // the other axes: placeholders, not measured
    for (int a = 0; a < 3; ++a) x.unknown_axis[a] = a != axis;
    x.capture_index = static_cast<int>(c.measurements.size());
    c.measurements.push_back(x);
  }
  if (header.empty()) throw stiffscope::app::RunError(path + ": holds no header line (is this the thesis's measured_extremes.csv?)");
  validate_campaign(c, m);
  return c;
}

// The corrected model as a device file: the source device file with a joint set "identified" (the nominal set with
// the selected shared joint effects, and compliance_scale folded into every finite spring) and the link modulus
// corrected. Effects that a device file cannot hold (per-leg joints, camera, clearance, base, load, encoder, drift)
// are listed in a comment and stay out.
std::string corrected_device_yaml(const DeviceModel& m, const JointSet& nominal, const Diagnosis& d) {
  YAML::Node root = YAML::LoadFile(m.source);
  Effects e;
  std::vector<std::string> left_out;
  int o = 0;
  for (int ci : d.final_fit.candidates) {
    const Candidate& c = candidate_library()[ci];
    const bool shared_joint = c.effect == "joint_stiffness" && c.name.size() > 4 && c.name.substr(c.name.size() - 4) == "_all";
    if (shared_joint || c.effect == "link_modulus" || c.effect == "compliance_scale")
      apply_candidate(c, d.final_fit.params.data() + o, e);
    else
      left_out.push_back(c.name);
    o += static_cast<int>(c.params.size());
  }
  JointSet j = scaled_joints(nominal, e, 0);
  double modulus = e.modulus_scale;
  if (e.compliance_scale != 1) {  // all springs softer by the same factor = compliance x factor (exact)
    for (auto& jj : j)
      for (int q = 0; q < 6; ++q)
        if (std::isfinite(jj[q]) && jj[q] > 0) jj[q] /= e.compliance_scale;
    modulus /= e.compliance_scale;
  }
  static const char* kDof[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};
  YAML::Node set;
  for (int k = 0; k < kJointsPerLeg; ++k)
    for (int q = 0; q < 6; ++q) {
      const double v = j[k][q];
      const std::string jn = "j" + std::to_string(k + 1);
      if (std::isinf(v)) set[jn][kDof[q]] = "rigid";
      else if (v == 0) set[jn][kDof[q]] = "free";
      else set[jn][kDof[q]] = v;
    }
  root["joint_sets"]["identified"] = set;
  root["material"]["E"] = root["material"]["E"].as<double>() * modulus;
  root["material"]["G"] = root["material"]["G"].as<double>() * modulus;
  root["name"] = root["name"].as<std::string>() + " (corrected by stiffscope diagnose)";
  YAML::Emitter out;
  out.SetDoublePrecision(12);
  out << root;
  std::string head = "# Written by stiffscope diagnose from " + m.source + ": joint set 'identified' and the link modulus\n"
                     "# carry the fitted shared joint / modulus / global-scale effects. Use: stiffscope predict --device THIS --joints identified\n";
  if (!left_out.empty()) {
    head += "# Not representable in a device file and left out:";
    for (const auto& n : left_out) head += " " + n;
    head += "\n";
  }
  return head + out.c_str() + "\n";
}

int run(const Options& o, bool quiet) {
  if (o.measured.empty() == o.thesis_csv.empty())
    throw CLI::ValidationError("give either --measured CAMPAIGN.json or --thesis-extremes CSV");
  if (o.sigma_mm && !o.measured.empty())
    throw CLI::ValidationError("--sigma-mm is the assumed sigma of --thesis-extremes values; a campaign carries its own covariances");
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Campaign c = o.measured.empty() ? thesis_campaign(o.thesis_csv, o.sigma_mm.value_or(0.05), m) : load_campaign(o.measured, m);
  DiagnosisContext ctx{o.model, &m, m.joint_set(o.joints), &c};
  DiagnoseOptions opt;
  opt.library = o.candidates;
  opt.max_effects = o.max_effects;
  opt.cross_validate = !o.no_cv;
  opt.design = !o.no_design;
  opt.whiteness_alpha = o.whiteness_alpha;
  const Diagnosis d = diagnose(ctx, opt);
  // every output's text first, so that a failure leaves no output half the set
  std::string device_text;
  if (!o.device_out.empty()) {
    try {
      device_text = corrected_device_yaml(m, ctx.joints, d);
    } catch (const YAML::Exception& e) {
      throw stiffscope::app::RunError(m.source + ": cannot be rewritten as the corrected device file (line " +
                                      std::to_string(e.mark.line + 1) + ")");
    }
  }
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, diagnosis_to_json(ctx, d));
  if (!o.device_out.empty()) stiffscope::recordings::write_file_atomically(o.device_out, device_text);
  if (!o.report_out.empty())
    stiffscope::recordings::write_report(
        stiffscope::app::diagnosis_report(ctx, d, "stiffscope diagnose: " + c.source), o.report_out);
  if (quiet) return 0;
  std::printf("noise floor %.4f mm (covariances)", d.noise_sigma_m * 1e3);
  if (d.noise_sigma_repeat_m >= 0) std::printf(", %.4f mm (repetitions)", d.noise_sigma_repeat_m * 1e3);
  std::printf("\nRMSE nominal per axis: %.4f %.4f %.4f mm\n", d.rmse_axis_nominal.x() * 1e3, d.rmse_axis_nominal.y() * 1e3,
              d.rmse_axis_nominal.z() * 1e3);
  for (const auto& p : d.audit.not_separable)
    std::printf("not separable with this plan: %s / %s (cos %.5f) - %s\n", p.a.c_str(), p.b.c_str(), p.cos, p.advice.c_str());
  std::printf("final residual %s (%zu whiteness tests, family-wise false-alarm level %.3g)\n",
              d.whiteness.white ? "white" : "NOT white", d.whiteness.tests.size(), d.whiteness.alpha_family);
  for (size_t i = 0; i < d.elements.size() && i < 3; ++i)
    std::printf("element %zu absorbing the nominal residual: %s (cos^2 %.3f, p %.3g)\n", i + 1, d.elements[i].location.c_str(),
                d.elements[i].cos2, d.elements[i].magnitude);
  if (d.has_design)
    for (const auto& p : d.design.confounded)
      std::printf("design: %s / %s separated by %s\n", p.a.c_str(), p.b.c_str(),
                  p.cheapest >= 0 ? (d.design.additions[p.cheapest].name + " (+" +
                                     std::to_string(d.design.additions[p.cheapest].extra_measurements) + " measurements)")
                                        .c_str()
                                  : "no load addition tried");
  std::printf("verdict: %s\n", d.verdict.c_str());
  return 0;
}

stiffscope::app::Register reg(
    "diagnose", "Diagnose the model-measurement gap of a campaign (where, which effect, how far)",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_input(app, io, "--measured", o->measured, "campaign", "the measured campaign (JSON)");
      a::add_input(app, io, "--thesis-extremes", o->thesis_csv, "thesis table",
                   "the thesis's measured_extremes.csv instead (measured nodes only, the along-load component)");
      a::add_sigma_mm(app, o->sigma_mm, 10.0, "with --thesis-extremes: the assumed sigma of its values (default 0.05 mm)");
      a::add_model(app, o->model, true);
      a::add_device(app, io, o->device);
      a::add_joints(app, o->joints);
      a::add_candidates(app, o->candidates, "comma-separated candidates the diagnosis may attribute (default: all)");
      a::add_integer(app, "--max-effects", o->max_effects, 1, 10, "forward-selection depth (default 3)");
      app.add_flag("--no-cv", o->no_cv, "skip leave-one-node-out and leave-one-plane-out (BIC only)");
      app.add_flag("--no-design", o->no_design, "skip the design help (augmented-plan audits)");
      a::add_real(app, "--whiteness-alpha", o->whiteness_alpha, {0, 1, true, true, ""},
                  "family-wise false-alarm level of the residual whiteness tests (default 0.01)");
      a::add_json(app, io, o->json_out, "the diagnosis to write");
      a::add_report(app, io, o->report_out);
      a::add_output(app, io, "--device-out", o->device_out,
                    "write the corrected model as a device file (joint set 'identified')");
      app.footer(a::examples({"stiffscope diagnose --measured campaign.json --report report.html --json diagnosis.json",
                              "stiffscope diagnose --thesis-extremes ../shared/data/thesis/measured_extremes.csv --sigma-mm 0.05"},
                             "Candidates (stiffscope candidates gives their meaning and units): " + a::candidate_names()));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
