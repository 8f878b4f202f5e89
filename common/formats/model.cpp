#include "common/formats/model.hpp"

#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "common/formats/json.hpp"

namespace marths::formats {
namespace {

constexpr const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
const char* unit_of(int d) { return d < 3 ? "m" : "rad"; }

StateSpace read_state_space(const Json& j, const std::string& f) {
  StateSpace m;
  m.a = read_matrix(member(j, "A"), f, "A");
  m.b = read_matrix(member(j, "B"), f, "B");
  m.c = read_matrix(member(j, "C"), f, "C");
  m.d = read_matrix(member(j, "D"), f, "D");
  check_model(m, f);
  return m;
}

std::vector<double> read_list(const Json& v, const std::string& f, const std::string& field) {
  if (!v.is_array()) throw std::runtime_error(fmt::format("{}: '{}' must be a list of numbers ({})", f, field, shown(v)));
  std::vector<double> out;
  for (std::size_t k = 0; k < v.size(); ++k) out.push_back(read_number_or_null(v[k], f, fmt::format("{}[{}]", field, k)));
  return out;
}

Json list(const std::vector<double>& v) {
  Json a = Json::array();
  for (double x : v) a.push_back(number(x));
  return a;
}

}  // namespace

void check_model(const StateSpace& m, const std::string& what) {
  const Eigen::Index n = m.a.rows();
  if (n == 0 || m.a.cols() != n) throw std::runtime_error(fmt::format("{}: A is {}x{}, not square", what, n, m.a.cols()));
  if (m.b.rows() != n || m.b.cols() != 6)
    throw std::runtime_error(fmt::format("{}: B is {}x{}, want {}x6 (six Cartesian inputs)", what, m.b.rows(), m.b.cols(), n));
  if (m.c.rows() != 6 || m.c.cols() != n)
    throw std::runtime_error(fmt::format("{}: C is {}x{}, want 6x{}", what, m.c.rows(), m.c.cols(), n));
  if (m.d.rows() != 6 || m.d.cols() != 6)
    throw std::runtime_error(fmt::format("{}: D is {}x{}, want 6x6", what, m.d.rows(), m.d.cols()));
  if (!m.a.allFinite() || !m.b.allFinite() || !m.c.allFinite() || !m.d.allFinite())
    throw std::runtime_error(fmt::format("{}: non-finite entries in A, B, C or D", what));
  const Eigen::VectorXcd ev = m.a.eigenvalues();
  for (Eigen::Index i = 0; i < ev.size(); ++i) {
    if (!(ev(i).real() < 0.0))
      throw std::runtime_error(fmt::format("{}: unstable model, eigenvalue {:.6g}{:+.6g}j of A", what, ev(i).real(), ev(i).imag()));
  }
}

Matrix6c response(const StateSpace& m, double f_hz) {
  const std::complex<double> s(0.0, 2.0 * std::numbers::pi * f_hz);
  const Eigen::Index n = m.a.rows();
  const Eigen::MatrixXcd si_a = s * Eigen::MatrixXcd::Identity(n, n) - m.a.cast<std::complex<double>>();
  const Eigen::MatrixXcd x = si_a.partialPivLu().solve(m.b.cast<std::complex<double>>());
  return m.c.cast<std::complex<double>>() * x + m.d.cast<std::complex<double>>();
}

void write_model_file(const std::filesystem::path& file, const ModelFile& m) {
  Json j;
  j["description"] =
      "MIMO model of the loading assembly, Cartesian command x_cmd (the controller's input before inverse "
      "kinematics) to measured Cartesian pose x_meas (string pots, forward kinematics); identified by marths sysid";
  j["test"] = m.test;
  j["test_hash"] = fmt::format("{:016x}", m.test_hash);
  j["form"] = "continuous-time state space: dx/dt = A x + B u, y = C x + D u; time in s";
  j["sampling_note"] =
      "fitted to data sampled at the simulation rate: u = Target x(k) (the controller interpolates it linearly at the "
      "control rate and holds each command one control period), y = x_meas(k) (the DAQ scan after the command of the "
      "step's last tick); the model therefore includes that interpolation and hold within the fitted band. A "
      "companion-form realisation: balance it before Riccati solves";
  Json inputs = Json::array(), outputs = Json::array();
  for (int d = 0; d < 6; ++d) {
    inputs.push_back({{"name", fmt::format("x_cmd_{}", kDof[d])}, {"unit", unit_of(d)}});
    outputs.push_back({{"name", fmt::format("x_meas_{}", kDof[d])}, {"unit", unit_of(d)}});
  }
  j["inputs"] = inputs;
  j["outputs"] = outputs;
  j["order_per_output"] = m.order_per_output;
  j["states"] = m.model.a.rows();
  j["state_description"] =
      "per output i, an observable canonical block of order_per_output states (blocks in output order); y_i is the "
      "first state of block i";
  j["A"] = matrix(m.model.a);
  j["B"] = matrix(m.model.b);
  j["C"] = matrix(m.model.c);
  j["D"] = matrix(m.model.d);
  Json rows = Json::array();
  for (std::size_t i = 0; i < m.rows.size(); ++i) {
    const ModelRow& r = m.rows[i];
    Json nums = Json::array(), poles = Json::array();
    for (const auto& n : r.numerators) nums.push_back(list(n));
    for (const auto& p : r.poles) poles.push_back(Json::array({number(p.real()), number(p.imag())}));
    rows.push_back({{"output", fmt::format("x_meas_{}", i < 6 ? kDof[i] : "?")},
                    {"denominator", list(r.denominator)},
                    {"numerators", nums},
                    {"poles", poles},
                    {"ceres_iterations", r.ceres_iterations},
                    {"cost_initial", number(r.cost_initial)},
                    {"cost_final", number(r.cost_final)}});
  }
  j["transfer_function"] = {{"form", "H_ij(s) = N_ij(s) / D_i(s), coefficients in descending powers of s"},
                            {"rows", rows}};
  const ModelFit& f = m.fit;
  j["fit"] = {{"band_hz", Json::array({number(f.band_low_hz), number(f.band_high_hz)})},
              {"lines", f.lines},
              {"sample_rate_hz", number(f.sample_rate_hz)},
              {"control_rate_hz", number(f.control_rate_hz)},
              {"segment_samples", f.segment_samples},
              {"averages", f.averages},
              {"weighting", "coherence gamma^2/(1-gamma^2) of the output, entries scaled by rms_in_j/rms_in_i"},
              {"excitation_rms", array6(f.excitation_rms)},
              {"relative_rms_error", matrix(f.relative_rms_error)},
              {"max_normalised_error", matrix(f.max_normalised_error)}};
  write_json(file, j);
}

ModelFile read_model_file(const std::filesystem::path& file) {
  const Json j = read_json(file);
  const std::string f = file.string();
  ModelFile m;
  m.model = read_state_space(j, f);
  m.test = read_string(member(j, "test"), f, "test");
  const std::string hash = read_string(member(j, "test_hash"), f, "test_hash");
  try {
    std::size_t used = 0;
    m.test_hash = std::stoull(hash, &used, 16);
    if (used != hash.size()) throw std::invalid_argument(hash);
  } catch (const std::exception&) {
    throw std::runtime_error(fmt::format("{}: 'test_hash' is not a hexadecimal hash (\"{}\")", f, hash));
  }
  m.order_per_output = read_int(member(j, "order_per_output"), f, "order_per_output");
  const Json& rows = member(member(j, "transfer_function"), "rows");
  if (!rows.is_array())
    throw std::runtime_error(fmt::format("{}: 'transfer_function.rows' must be a list ({})", f, shown(rows)));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Json& r = rows[i];
    const std::string base = fmt::format("transfer_function.rows[{}]", i);
    ModelRow row;
    row.denominator = read_list(member(r, "denominator"), f, base + ".denominator");
    const Json& nums = member(r, "numerators");
    if (!nums.is_array())
      throw std::runtime_error(fmt::format("{}: '{}.numerators' must be a list ({})", f, base, shown(nums)));
    for (std::size_t k = 0; k < nums.size(); ++k)
      row.numerators.push_back(read_list(nums[k], f, fmt::format("{}.numerators[{}]", base, k)));
    const Json& poles = member(r, "poles");
    if (!poles.is_array())
      throw std::runtime_error(fmt::format("{}: '{}.poles' must be a list ({})", f, base, shown(poles)));
    for (std::size_t k = 0; k < poles.size(); ++k) {
      const std::vector<double> p = read_list(poles[k], f, fmt::format("{}.poles[{}]", base, k));
      if (p.size() != 2)
        throw std::runtime_error(fmt::format("{}: '{}.poles[{}]' must be [re, im] ({})", f, base, k, shown(poles[k])));
      row.poles.emplace_back(p[0], p[1]);
    }
    row.ceres_iterations = read_int(member(r, "ceres_iterations"), f, base + ".ceres_iterations");
    row.cost_initial = read_number_or_null(member(r, "cost_initial"), f, base + ".cost_initial");
    row.cost_final = read_number_or_null(member(r, "cost_final"), f, base + ".cost_final");
    m.rows.push_back(std::move(row));
  }
  const Json& fit = member(j, "fit");
  const std::vector<double> band = read_list(member(fit, "band_hz"), f, "fit.band_hz");
  if (band.size() != 2) throw std::runtime_error(fmt::format("{}: 'fit.band_hz' must be [low, high]", f));
  m.fit.band_low_hz = band[0];
  m.fit.band_high_hz = band[1];
  m.fit.lines = read_int(member(fit, "lines"), f, "fit.lines");
  m.fit.sample_rate_hz = read_number(member(fit, "sample_rate_hz"), f, "fit.sample_rate_hz");
  m.fit.control_rate_hz = read_number(member(fit, "control_rate_hz"), f, "fit.control_rate_hz");
  m.fit.segment_samples = read_int(member(fit, "segment_samples"), f, "fit.segment_samples");
  m.fit.averages = read_int(member(fit, "averages"), f, "fit.averages");
  m.fit.excitation_rms = read_array6(member(fit, "excitation_rms"), f, "fit.excitation_rms");
  m.fit.relative_rms_error = read_matrix(member(fit, "relative_rms_error"), f, "fit.relative_rms_error", true);
  m.fit.max_normalised_error = read_matrix(member(fit, "max_normalised_error"), f, "fit.max_normalised_error", true);
  return m;
}

StateSpace load_model(const std::filesystem::path& file) { return read_state_space(read_json(file), file.string()); }

double model_control_rate(const std::filesystem::path& file) {
  try {
    const Json j = read_json(file);
    const Json& r = member(member(j, "fit"), "control_rate_hz");
    return r.is_number() ? r.get<double>() : 0.0;
  } catch (const std::runtime_error&) {
    return 0.0;
  }
}

}  // namespace marths::formats
