// stiffscope predict: the model's compliance map (27 thesis nodes or one node) as JSON, CSV or a table.
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;
using stiffscope::app::RunError;

struct Options {
  ModelKind model = ModelKind::Vjm;
  std::string device;
  std::optional<double> force_n;  // not given: the device file's load
  std::string joints = "thesis";
  std::string json_out, csv_out;
  std::optional<Vec3> node_m;  // not given: the 27 thesis nodes
  bool quiet = false;          // an output goes to stdout: no table
};

struct Direction {
  const char* name;
  int axis;
  double sign;
};
constexpr Direction kDirections[3] = {{"+u1", 0, +1}, {"+u2", 1, +1}, {"-u3", 2, -1}};

struct NodeResult {
  Vec3 position;
  Mat6 k;
  std::array<Vec3, 3> displacement;  // m, per direction
};

int run(const Options& o) {
  const ModelKind kind = o.model;
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const JointSet& joints = m.joint_set(o.joints);
  const double f = o.force_n.value_or(m.default_force_n);
  std::vector<Vec3> nodes;
  if (o.node_m) {
    nodes.push_back(*o.node_m);
  } else {
    for (const Vec3& v : thesis_grid(m)) nodes.push_back(v);
  }
  std::vector<NodeResult> results;
  for (const Vec3& w : nodes) {
    DevicePose pose;
    try {
      pose = inverse_kinematics(m, w);
    } catch (const KinematicsError& e) {
      std::ostringstream s;
      s << "node (" << w.x() * 1e3 << ", " << w.y() * 1e3 << ", " << w.z() * 1e3 << ") mm: " << e.what();
      throw RunError(s.str());
    }
    NodeResult r{w, wrist_stiffness(kind, m, pose, joints), {}};
    for (int d = 0; d < 3; ++d) {
      Vec6 wr = Vec6::Zero();
      wr[kDirections[d].axis] = kDirections[d].sign * f;
      r.displacement[d] = compliant_displacement(r.k, wr).head<3>();
    }
    results.push_back(r);
  }

  if (!o.json_out.empty()) {
    nlohmann::json j;
    j["model"] = model_name(kind);
    j["device"] = m.source;
    j["joints"] = o.joints;
    j["force_n"] = f;
    j["units"] = {{"position_mm", "mm"}, {"displacement_mm", "mm"},
                  {"stiffness_6x6", "SI, row-major, twist [dP (m); delta (rad)] -> wrench [F (N); M (N m)] at W_r"}};
    j["nodes"] = nlohmann::json::array();
    for (const auto& r : results) {
      nlohmann::json n;
      n["position_mm"] = {r.position.x() * 1e3, r.position.y() * 1e3, r.position.z() * 1e3};
      std::vector<double> k(36);
      for (int a = 0; a < 6; ++a)
        for (int b = 0; b < 6; ++b) k[6 * a + b] = r.k(a, b);
      n["stiffness_6x6"] = k;
      for (int d = 0; d < 3; ++d) {
        const Vec3 x = r.displacement[d] * 1e3;
        n["displacement_mm"][kDirections[d].name] = {x.x(), x.y(), x.z()};
      }
      j["nodes"].push_back(n);
    }
    stiffscope::recordings::write_file_atomically(o.json_out, j.dump(1) + "\n");
  }
  if (!o.csv_out.empty()) {
    std::ostringstream s;
    s << std::setprecision(10) << "u1_mm,u2_mm,u3_mm";
    for (const auto& d : kDirections) s << ",d" << d.name << "_x_mm,d" << d.name << "_y_mm,d" << d.name << "_z_mm";
    for (int a = 0; a < 6; ++a)
      for (int b = 0; b < 6; ++b) s << ",K" << a + 1 << b + 1;
    s << "\n";
    for (const auto& r : results) {
      s << r.position.x() * 1e3 << "," << r.position.y() * 1e3 << "," << r.position.z() * 1e3;
      for (const auto& x : r.displacement) s << "," << x.x() * 1e3 << "," << x.y() * 1e3 << "," << x.z() * 1e3;
      for (int a = 0; a < 6; ++a)
        for (int b = 0; b < 6; ++b) s << "," << r.k(a, b);
      s << "\n";
    }
    stiffscope::recordings::write_file_atomically(o.csv_out, s.str());
  }
  if (!o.quiet) {
    std::printf("model %s, joints %s, %.3f N at the wrist; displacement along the load, mm\n", model_name(kind),
                o.joints.c_str(), f);
    std::printf("   u1    u2    u3 |    +u1     +u2     -u3\n");
    for (const auto& r : results)
      std::printf("%5.0f %5.0f %5.0f | %7.4f %7.4f %7.4f\n", r.position.x() * 1e3, r.position.y() * 1e3,
                  r.position.z() * 1e3, r.displacement[0].x() * 1e3, r.displacement[1].y() * 1e3,
                  r.displacement[2].z() * 1e3);
  }
  return 0;
}

stiffscope::app::Register reg(
    "predict", "Predict the compliance map (27 thesis nodes, or --node) with the VJM or SMA model",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_model(app, o->model, false);
      a::add_device(app, io, o->device);
      a::add_real(app, "--force-n", o->force_n, {0, 1e4, true, false, "N"}, "load magnitude (default: the device file's, 6.867 N)");
      a::add_joints(app, o->joints);
      app.add_option_function<std::string>(
             "--node",
             [o](const std::string& s) {
               const auto v = a::parse_triple(s, "--node", "mm");
               o->node_m = Vec3(v[0], v[1], v[2]) * 1e-3;
             },
             "one node u1,u2,u3 in mm instead of the 27-node grid")
          ->type_name("X,Y,Z");
      a::add_json(app, io, o->json_out, "write the map as JSON to this file");
      a::add_output(app, io, "--csv", o->csv_out, "write the map as CSV to this file ('-' = standard output)", true);
      app.footer(a::examples({"stiffscope predict --model sma --joints thesis",
                              "stiffscope predict --node 220,220,220 --force-n 10 --json centre.json"}));
      return [o, &io] {
        o->quiet = io.stdout_taken();
        return run(*o);
      };
    });

}  // namespace
