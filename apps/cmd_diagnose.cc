// stiffscope diagnose: where / which / how far for a measured campaign (analysis/diagnosis.hpp).
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.hpp"
#include "options.hpp"
#include "report_output.hpp"
#include "stiffscope/report/diagnosis_report.hpp"
#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/thesis_extremes.hpp"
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

int run(const Options& o) {
  const ModelKind kind = stiffscope::app::full_model_option(o.model);
  const DeviceModel m = stiffscope::app::device_option(o.device);
  if (o.measured.empty() == o.thesis_csv.empty())
    throw CLI::ValidationError("--measured", "give either --measured CAMPAIGN.json or --thesis-extremes CSV");
  DiagnoseOptions opt;
  if (!o.library.empty()) {
    try {
      opt.library = parse_candidate_list(candidate_library(), o.library);
    } catch (const std::invalid_argument& e) {
      throw CLI::ValidationError("--library", e.what());
    }
  }
  opt.max_effects = o.max_effects;
  opt.cross_validate = !o.no_cv;
  opt.design = !o.no_design;
  opt.whiteness_alpha = o.whiteness_alpha;
  try {
    opt.check();
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError("--whiteness-alpha/--max-effects", e.what());
  }
  const Campaign c = o.measured.empty() ? load_thesis_extremes(o.thesis_csv, o.thesis_sigma_mm * 1e-3, m) : load_campaign(o.measured, m);
  const DiagnosisContext ctx{kind, &m, m.joint_set(o.joints), &c};
  const CampaignModel model(ctx);
  const Diagnosis d = diagnose(model, opt);
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, diagnosis_to_json(model, d));
  if (!o.write_device.empty())
    stiffscope::recordings::write_file_atomically(
        o.write_device, corrected_device_file(m, ctx.joints, model.table(), d.final_fit(), "stiffscope diagnose").yaml);
  if (!o.report_out.empty())
    stiffscope::app::write_report(stiffscope::report::diagnosis_report(model, d, "stiffscope diagnose: " + c.source), o.report_out);
  for (const auto& line : stiffscope::report::diagnosis_summary(model, d)) std::printf("%s\n", line.c_str());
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
