// The real-time rules of Compensator's calls: no heap allocation after construction (the global operator new of this
// test executable counts while a flag is set), bit-identical outputs for the same inputs (twice, and across two
// instances), and the same stages for every force (no data-dependent path: the cost cannot depend on the force).
#include <gtest/gtest.h>
// GCC 12 sees the replaced operator delete free() what the replaced operator new malloc()ed as a mismatch.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <new>
#include <random>
#include <type_traits>
#include <utility>
#include <vector>

#include "stiffscope/compensation/compliance_map.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
void* counted_alloc(std::size_t n, std::size_t align = 0) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = align ? std::aligned_alloc(align, (n + align - 1) / align * align) : std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void* operator new(std::size_t n, std::align_val_t a) { return counted_alloc(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_alloc(n, static_cast<std::size_t>(a)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

using namespace stiffscope::compensation;
namespace an = stiffscope::analysis;

struct Call {
  std::array<double, 3> crank;
  Vec6 wrench;
  Vec3 torque;
};

// Random crank angles (some poses unreachable, some outside the box), wrenches up to 3x the
// thesis load with moments, a few non-finite inputs.
std::vector<Call> random_calls(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> th(-1.4, 1.4), box(-1.1, 1.1), f(-20, 20), m(-0.5, 0.5);
  std::vector<Call> calls(n);
  for (int i = 0; i < n; ++i) {
    auto& d = i % 2 ? th : box;  // half over the whole crank range, half at the cube's crank angles (+-67 deg)
    calls[i].crank = {d(rng), d(rng), d(rng)};
    calls[i].wrench << f(rng), f(rng), f(rng), m(rng), m(rng), m(rng);
    calls[i].torque = Vec3(m(rng), m(rng), m(rng));
    if (i % 997 == 0) calls[i].wrench[1] = std::numeric_limits<double>::quiet_NaN();
  }
  return calls;
}

const Compensator& vjm() {
  static const Compensator c = Compensator::from_file(an::default_device_path());
  return c;
}

const Compensator& with_map() {
  static const Compensator c = [] {
    Compensator x = Compensator::from_file(an::default_device_path());
    MapOptions o;
    o.error_samples = 10;
    x.use_map(std::make_shared<const ComplianceMap>(ComplianceMap::build(x, o)));
    return x;
  }();
  return c;
}

TEST(CompensationRealtime, TenThousandCallsAllocateNothing) {
  const std::array<double, 3> th{};
  const Vec6 w0 = Vec6::Zero();
  const Vec3 t0 = Vec3::Zero();
  static_assert(noexcept(std::declval<const Compensator&>().compensate(th, w0)), "the call cannot throw");
  static_assert(noexcept(std::declval<const Compensator&>().compensate_torques(th, t0)), "the call cannot throw");
  static_assert(noexcept(std::declval<const Compensator&>().compensate_exact(th, w0)), "the call cannot throw");
  static_assert(noexcept(std::declval<const Compensator&>().compensate_map(th, w0)), "the call cannot throw");
  CompensatorOptions sma_o;
  sma_o.model = an::ModelKind::Sma;
  sma_o.include_gravity = true;
  sma_o.clearance_m = Vec3::Constant(3e-5);
  const Compensator sma = Compensator::from_file(an::default_device_path(), sma_o);
  const std::vector<Call> calls = random_calls(10000, 3);
  const Compensator& map = with_map();
  const Compensator& exact = vjm();  // constructed before the counting starts
  (void)exact;
  double sink = 0;
  int valid = 0;
  g_allocations = 0;
  g_counting = true;
  for (std::size_t i = 0; i < calls.size(); ++i) {
    const Call& c = calls[i];
    const Compensation a = vjm().compensate(c.crank, c.wrench);
    const Compensation b = map.compensate(c.crank, c.wrench);
    const Compensation t = vjm().compensate_torques(c.crank, c.torque);
    sink += a.displacement[0] + b.displacement[1] + t.displacement[2];
    valid += (a.flags & (kUnreachable | kInvalidInput)) == 0;
    if (i % 10 == 0) sink += sma.compensate(c.crank, c.wrench).displacement[2];
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0) << "heap allocations during 10^4 x 3 calls (+ 10^3 SMA with gravity)";
  EXPECT_GT(valid, 100) << "the random calls must include valid poses, or the test proves nothing";
  // The counter works: the same counting sees an allocation.
  g_counting = true;
  auto* p = new std::vector<double>(10);
  g_counting = false;
  EXPECT_GE(g_allocations.load(), 1);
  delete p;
  EXPECT_TRUE(std::isfinite(sink) || std::isnan(sink));
}

bool same_bits(const Compensation& a, const Compensation& b) {
  return std::memcmp(a.displacement.data(), b.displacement.data(), sizeof(double) * 6) == 0 &&
         std::memcmp(a.corrected_wrist_m.data(), b.corrected_wrist_m.data(), sizeof(double) * 3) == 0 &&
         a.flags == b.flags && a.stages == b.stages;
}

TEST(CompensationRealtime, SameInputsGiveBitIdenticalOutputsTwiceAndAcrossInstances) {
  const Compensator second = Compensator::from_file(an::default_device_path());
  const std::vector<Call> calls = random_calls(2000, 5);
  int checked = 0;
  for (const Call& c : calls) {
    const Compensation a = vjm().compensate(c.crank, c.wrench), b = vjm().compensate(c.crank, c.wrench);
    const Compensation d = second.compensate(c.crank, c.wrench);
    const Compensation m1 = with_map().compensate(c.crank, c.wrench), m2 = with_map().compensate(c.crank, c.wrench);
    ASSERT_TRUE(same_bits(a, b));
    ASSERT_TRUE(same_bits(a, d));
    ASSERT_TRUE(same_bits(m1, m2));
    checked += (a.flags & (kUnreachable | kInvalidInput)) == 0;
  }
  EXPECT_GT(checked, 50);
}

TEST(CompensationRealtime, TheStagesDoNotDependOnTheForce) {
  CompensatorOptions o;
  o.clearance_m = Vec3::Constant(3e-5);
  o.include_gravity = true;
  const Compensator c = Compensator::from_file(an::default_device_path(), o);
  const std::array<double, 3> crank{0.2, -0.3, 0.4};
  std::vector<Vec6> loads;
  for (double f : {0.0, 1e-300, 4.9e-324, 6.867, -6.867, 1e4, -1e6}) {
    Vec6 w = Vec6::Zero();
    w.head<3>() = Vec3(f, -0.5 * f, 0.25 * f);
    loads.push_back(w);
  }
  const Compensation ref = c.compensate(crank, loads[0]);
  EXPECT_EQ(ref.flags, 0u);
  EXPECT_EQ(ref.stages, kStageInputs | kStageKinematics | kStageModel | kStageSolve | kStageGravity | kStageClearance);
  for (const Vec6& w : loads) {
    const Compensation r = c.compensate(crank, w);
    EXPECT_EQ(r.stages, ref.stages) << "force " << w.transpose();
    EXPECT_EQ(r.flags & ~std::uint32_t(kForceBeyondRange), ref.flags);
  }
  const Compensation m0 = with_map().compensate(crank, loads[0]);
  for (const Vec6& w : loads) EXPECT_EQ(with_map().compensate(crank, w).stages, m0.stages);
  EXPECT_EQ(m0.stages, kStageInputs | kStageMap | kStageSolve);
}

}  // namespace
#pragma GCC diagnostic pop
