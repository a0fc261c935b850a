// stiffscope diagnose: where / which / how far for a measured campaign (analysis/diagnosis.hpp).
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.hpp"
#include "options.hpp"
#include "diagnosis_report.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

struct Options {
  std::string measured, device, json_out, report_out, model = "vjm", joints = "thesis", library;
  std::string thesis_csv, write_device;
  double thesis_sigma_mm = 0.05;
  int max_effects = 3;
  bool no_cv = false, no_design = false;
  double whiteness_alpha = 0.01;
};
auto opts = std::make_shared<Options>();

std::vector<int> parse_library(const std::string& s, const char* option) {
  std::vector<int> out;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, ',')) {
    const int c = find_candidate(item);
    if (c < 0) {
      std::string names;
      for (const auto& k : candidate_library()) names += (names.empty() ? "" : ", ") + k.name;
      throw CLI::ValidationError(option, "unknown candidate '" + item + "' (known: " + names + ")");
    }
    out.push_back(c);
  }
  return out;
}

// The thesis's measured extremes (../shared/data/thesis/measured_extremes.csv) as a campaign: only the rows at
// measured nodes (on_grid = yes), only the component along the load is known; the two other axes are entered as 0
// with a 5 mm sigma so that they carry no information. The along-load sigma is assumed (--thesis-sigma-mm).
Campaign thesis_campaign(const std::string& path, double sigma_mm, const DeviceModel& m) {
  std::ifstream in(path);
  if (!in) throw stiffscope::app::RunError(path + ": cannot be read");
  std::string line;
  std::vector<std::string> header;
  Campaign c;
  c.source = path;
  int row = 0;
  while (std::getline(in, line)) {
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
    auto col = [&](const std::string& name) -> std::string {
      for (size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return i < f.size() ? f[i] : "";
      throw stiffscope::app::RunError(path + ": column '" + name + "' is missing");
    };
    if (col("on_grid") != "yes") continue;
    Measurement x;
    try {
      x.node_m = Vec3(std::stod(col("u1_mm")), std::stod(col("u2_mm")), std::stod(col("u3_mm"))) * 1e-3;
      x.direction = col("load_dir");
      const auto [axis, sign] = parse_direction(x.direction);
      x.load_level_n = m.default_force_n;
      x.load_n = Vec3::Zero();
      x.load_n[axis] = sign * x.load_level_n;
      x.displacement_m = Vec3::Zero();
      x.displacement_m[axis] = std::stod(col("displacement_mm")) * 1e-3;
      Mat3 cv = Mat3::Identity() * 25e-6;
      cv(axis, axis) = sigma_mm * sigma_mm * 1e-6;
      x.set_translation_covariance(cv);
    } catch (const std::invalid_argument&) {
      throw stiffscope::app::RunError(path + ": row " + std::to_string(row) + " holds a value that is not a number or a direction");
    }
    x.capture_index = static_cast<int>(c.measurements.size());
    c.measurements.push_back(x);
  }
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

int run(const Options& o) {
  const ModelKind kind = stiffscope::app::full_model_option(o.model);
  const DeviceModel m = stiffscope::app::device_option(o.device);
  if (o.measured.empty() == o.thesis_csv.empty())
    throw CLI::ValidationError("--measured", "give either --measured CAMPAIGN.json or --thesis-extremes CSV");
  const Campaign c = o.measured.empty() ? thesis_campaign(o.thesis_csv, o.thesis_sigma_mm, m) : load_campaign(o.measured, m);
  DiagnosisContext ctx{kind, &m, m.joint_set(o.joints), &c};
  DiagnoseOptions opt;
  if (!o.library.empty()) opt.library = parse_library(o.library, "--library");
  opt.max_effects = o.max_effects;
  opt.cross_validate = !o.no_cv;
  opt.design = !o.no_design;
  if (!(o.whiteness_alpha > 0 && o.whiteness_alpha < 1))
    throw CLI::ValidationError("--whiteness-alpha", "must lie strictly between 0 and 1");
  opt.whiteness_alpha = o.whiteness_alpha;
  const Diagnosis d = diagnose(ctx, opt);
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, diagnosis_to_json(ctx, d));
  if (!o.write_device.empty())
    stiffscope::recordings::write_file_atomically(o.write_device, corrected_device_yaml(m, ctx.joints, d));
  if (!o.report_out.empty())
    stiffscope::recordings::write_report(
        stiffscope::app::diagnosis_report(ctx, d, "stiffscope diagnose: " + c.source), o.report_out);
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

stiffscope::app::Register reg("diagnose", "Diagnose the model-measurement gap of a campaign (where, which effect, how far)",
                              [](CLI::App& app) {
                                app.add_option("--measured", opts->measured, "campaign JSON");
                                app.add_option("--thesis-extremes", opts->thesis_csv,
                                               "the thesis's measured_extremes.csv instead (measured nodes only, along-load component)");
                                app.add_option("--thesis-sigma-mm", opts->thesis_sigma_mm, "assumed sigma of the thesis values")
                                    ->capture_default_str();
                                app.add_option("--model", opts->model, "vjm | sma")->capture_default_str();
                                app.add_option("--device", opts->device, "device file (default config/hiphad.yaml)");
                                app.add_option("--joints", opts->joints, "nominal joint stiffness set")->capture_default_str();
                                app.add_option("--library", opts->library, "comma-separated candidates (default: all)");
                                app.add_option("--max-effects", opts->max_effects, "forward-selection depth")->capture_default_str();
                                app.add_flag("--no-cv", opts->no_cv, "skip leave-one-node-out and leave-one-plane-out (BIC only)");
                                app.add_flag("--no-design", opts->no_design, "skip the design help (augmented-plan audits)");
                                app.add_option("--whiteness-alpha", opts->whiteness_alpha,
                                               "family-wise false-alarm level of the residual whiteness tests")
                                    ->capture_default_str();
                                app.add_option("--json", opts->json_out, "diagnosis JSON to write");
                                app.add_option("--report", opts->report_out,
                                               "self-contained HTML report to write (figures as CSV beside it)");
                                app.add_option("--write-device", opts->write_device,
                                               "write the corrected model as a device file (joint set 'identified')");
                                return [] { return run(*opts); };
                              });

}  // namespace
