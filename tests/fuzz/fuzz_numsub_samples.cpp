// numsub's handling of received Restoring samples (services/numsub:
// check_restoring, then the model's step with what was accepted), for the
// paper's SDOF and a 3-DOF Matrix Market structure. The input is a sequence
// of samples with any bytes in their fields.
// Handled: a foreign, stale or non-finite sample is never integrated; a step
// with an accepted one either gives finite Targets or stops the test with
// its code (never a non-finite Target to the controller).
#include <array>
#include <memory>
#include <vector>

#include "common/config.hpp"
#include "services/numsub/numsub_model.hpp"
#include "services/numsub/restoring_check.hpp"
#include "tests/fuzz/fuzz_samples.hpp"
#include "tests/fuzz/test_definition_checks.hpp"

namespace {

using namespace marths;

const char* const kSdof = R"(test: {name: fuzz-sdof, duration: 1 s}
ground_motion: {file: record.AT2, scale: 40 %}
structure: {type: sdof}
plant: {lbcb: {pins: pins.txt}}
)";

const char* const kMatrixMarket = R"(test: {name: fuzz-3dof, duration: 1 s}
ground_motion: {file: record.AT2, scale: 40 %}
structure:
  type: matrix_market
  mass: M.mtx
  stiffness: K.mtx
  ground_influence: {x: 1}
  damping: {type: rayleigh, ratio: 5 %, modes: [1, 2]}
  integrator: {method: sdirk2}
  interfaces: [{site: 0, dofs: [0], cartesian: [x]}]
plant: {model: axis}
)";

struct Case {
  TestDefinition t;
  std::vector<GroundMotion> records;
};

const Case& test_case(int which) {
  static const std::array<Case, 2> cases = [] {
    fuzz::definition_fixtures();
    std::array<Case, 2> c;
    const char* const text[2] = {kSdof, kMatrixMarket};
    for (int i = 0; i < 2; ++i) {
      const std::filesystem::path p = fuzz::work_dir() / ("numsub" + std::to_string(i) + ".yaml");
      std::ofstream(p) << text[i];
      c[i].t = load_test(p);
      for (const auto& g : c[i].t.ground_motions) c[i].records.push_back(load_ground_motion(g.file, g.scale));
    }
    return c;
  }();
  return cases[static_cast<std::size_t>(which)];
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths::numsub;
  FuzzedDataProvider in(data, size);
  const Case& c = test_case(in.ConsumeIntegralInRange<int>(0, 1));
  SubstructureModel model(c.t, c.records);
  const std::size_t n_if = model.interfaces();
  std::vector<BoundaryState> boundary(n_if);
  if (model.targets(boundary) != StepCode::ok) marths::fuzz::fail("the targets of step 0");
  std::vector<Vec6> r_e(n_if, Vec6{});
  std::vector<char> got(n_if, 0);
  for (int n = 0; n < 2000 && in.remaining_bytes() > 0; ++n) {
    const std::uint64_t k = model.step_index();
    Vec6 x{}, r{};
    for (int i = 0; i < 6; ++i) {
      x[i] = marths::fuzz::any_double(in, 0.05);
      r[i] = marths::fuzz::any_double(in, 2e3);
    }
    RestoringFields s;
    s.interface = in.ConsumeIntegralInRange<int>(0, 15) == 0 ? -1 : 0;
    s.step = marths::fuzz::any_index(in, k);
    s.test_hash = marths::fuzz::any_hash(in, c.t.hash);
    s.x_meas = x.data();
    s.r_meas = r.data();
    const RestoringVerdict v = check_restoring(s, c.t.hash, k, got[0] != 0);
    if (v == RestoringVerdict::foreign || v == RestoringVerdict::non_finite) return 0;  // the test stops
    if (v != RestoringVerdict::accept) continue;
    r_e[0] = r;
    got[0] = 1;
    const StepCode code = model.step(r_e, boundary);
    std::fill(got.begin(), got.end(), 0);
    if (code != StepCode::ok) return 0;  // end of record, or stopped with its code
    for (const BoundaryState& b : boundary) {
      for (int i = 0; i < 6; ++i) {
        marths::fuzz::require_finite(b.x[i], "a Target's x");
        marths::fuzz::require_finite(b.v[i], "a Target's v");
        marths::fuzz::require_finite(b.a[i], "a Target's a");
      }
    }
  }
  return 0;
}
