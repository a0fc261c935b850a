// The base spring's translation (EFFECTS.md: base_compliance_mm_per_n, and the full base_compliance_6x6_mm_mrad_per_n_nm
// that this effect also reads): the base or fixture gives way under the load. The base spring's rotation is the effect
// base_rotation (base_rotation.cc); both write Effects::base_compliance, whose positive semi-definiteness is checked here.
#include <Eigen/Eigenvalues>

#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

const char* k6x6 = "base_compliance_6x6_mm_mrad_per_n_nm";  // rows [dx dy dz (mm) rx ry rz (mrad)], cols [F (N) M (N m)]

Mat6 six_by_six(const YAML::Node& v, const std::string& path) {
  Mat6 c;
  try {
    const auto rows = v.as<std::vector<std::vector<double>>>();
    if (rows.size() != 6) refuse(path, k6x6, "needs six rows of six numbers");
    for (int a = 0; a < 6; ++a) {
      if (rows[a].size() != 6) refuse(path, k6x6, "needs six rows of six numbers");
      for (int b = 0; b < 6; ++b) c(a, b) = rows[a][b] * 1e-3;
    }
  } catch (const YAML::Exception&) {
    refuse(path, k6x6, "must be six rows of six numbers");
  }
  if (!c.allFinite()) refuse(path, k6x6, "holds a non-finite number");
  if ((c - c.transpose()).norm() > 1e-9 * c.norm()) refuse(path, k6x6, "must be symmetric");
  return c;
}

class BaseTranslation final : public EffectType {
 public:
  std::string name() const override { return "base_compliance"; }
  std::vector<std::string> yaml_keys() const override { return {"base_compliance_mm_per_n", k6x6}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    if (k == k6x6) {
      e.base_compliance += six_by_six(v, path);
      return;
    }
    const Vec3 c = vec3(v, path, k) * 1e-3;  // the translational diagonal of the base spring
    if (c.minCoeff() < 0) refuse(path, k, "must not be negative");
    e.base_compliance.diagonal().head<3>() += c;
  }
  void check_file(const std::string& path, const Effects& e) const override {
    if (!(e.base_compliance.array() != 0).any()) return;
    const Eigen::SelfAdjointEigenSolver<Mat6> es(e.base_compliance);
    if (es.eigenvalues().minCoeff() < -1e-9 * es.eigenvalues().cwiseAbs().maxCoeff())
      throw std::runtime_error(path + ": the base spring (base_compliance_*, base_rotation_*) is not positive semi-definite");
  }
  bool active(const Effects& e) const override { return !e.base_compliance.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "base_compliance";
    c.location = "base / fixture (translation, base axes)";
    c.meaning = "the base or fixture gives way under the load (a translational spring between the device and ground)";
    c.effect = "base_compliance_mm_per_n";
    c.drives = "base spring translational diagonal += p (0.01 mm/N)";
    c.draw_positive = true;
    c.mimics_load_curvature = true;
    c.params = three("c", "0.01 mm/N", 1e-5, 0, kUnbounded, 0, 10);
    c.separation = "add both load signs and a second load level at every node (a clearance is a force-independent step)";
    c.apply = [](const double* p, Effects& e) { e.base_compliance.diagonal().head<3>() += Vec3(p[0], p[1], p[2]) * 1e-5; };
    c.state = per_axis("base / fixture compliance", "um/N", 10);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> base_translation_effect() { return std::make_shared<BaseTranslation>(); }

}  // namespace stiffscope::analysis::effects
