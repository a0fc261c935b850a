// stiffscope diagnose: where / which / how far for a measured campaign (analysis/diagnosis.hpp).
#include <cmath>
#include <cstdio>
#include <optional>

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
  std::string measured, device, json_out, report_out, joints = "thesis";
  ModelKind model = ModelKind::Vjm;
  std::vector<int> candidates;  // empty: the whole library
  std::string thesis_csv, device_out;
  std::optional<double> sigma_mm;  // --thesis-extremes only; not given: 0.05 mm
  int max_effects = 3;
  bool no_cv = false, no_design = false;
  double whiteness_alpha = 0.01;
  void check() const {
    if (measured.empty() == thesis_csv.empty()) throw std::invalid_argument("give either --measured CAMPAIGN.json or --thesis-extremes CSV");
    if (sigma_mm && !measured.empty())
      throw std::invalid_argument("--sigma-mm is the assumed sigma of --thesis-extremes values; a campaign carries its own covariances");
  }
};

int run(const Options& o, bool quiet) {
  stiffscope::app::check_usage(o);
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  DiagnoseOptions opt;
  opt.library = o.candidates;
  opt.max_effects = o.max_effects;
  opt.cross_validate = !o.no_cv;
  opt.design = !o.no_design;
  opt.whiteness_alpha = o.whiteness_alpha;
  opt.check();
  const Campaign c = o.measured.empty() ? load_thesis_extremes(o.thesis_csv, o.sigma_mm.value_or(0.05) * 1e-3, m)
                                        : load_campaign(o.measured, m);
  const DiagnosisContext ctx{o.model, &m, m.joint_set(o.joints), &c};
  const CampaignModel model(ctx);
  const Diagnosis d = diagnose(model, opt);
  // every output's text first, so that a failure leaves no output half the set
  const std::string device_text =
      o.device_out.empty() ? "" : corrected_device_file(m, ctx.joints, model.table(), d.final_fit(), "stiffscope diagnose").yaml;
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, diagnosis_to_json(model, d));
  if (!o.device_out.empty()) stiffscope::recordings::write_file_atomically(o.device_out, device_text);
  if (!o.report_out.empty())
    stiffscope::app::write_report(stiffscope::report::diagnosis_report(model, d, "stiffscope diagnose: " + c.source), o.report_out);
  if (quiet) return 0;
  for (const auto& line : stiffscope::report::diagnosis_summary(model, d)) std::printf("%s\n", line.c_str());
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
