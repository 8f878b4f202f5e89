#include "services/marths/sysid_cmd.hpp"

#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstring>
#include <fstream>
#include <iostream>
#include <numbers>
#include <sstream>

#include <fmt/format.h>

#include "common/config.hpp"
#include "common/formats/json.hpp"
#include "common/formats/model.hpp"
#include "services/marths/run.hpp"
#include "services/marths/sysid/emulator_frf.hpp"
#include "common/excitation.hpp"
#include "services/marths/sysid/fit.hpp"
#include "services/marths/sysid/frf.hpp"

extern char** environ;

namespace marths::launcher {
namespace {

using cd = std::complex<double>;
constexpr const char* kDof[6] = {"x", "y", "z", "rx", "ry", "rz"};
const char* unit_of(int d) { return d < 3 ? "m" : "rad"; }

using formats::Json;
using formats::number;

Json jmatrix(const Eigen::MatrixXd& m) { return formats::matrix(m); }

// [line][i][j] of the real or imaginary part.
Json jcomplex_lines(const std::vector<Eigen::MatrixXcd>& h, bool imag) {
  Json lines = Json::array();
  for (const Eigen::MatrixXcd& l : h) lines.push_back(jmatrix(imag ? Eigen::MatrixXd(l.imag()) : Eigen::MatrixXd(l.real())));
  return lines;
}

Json jdof() { return Json::array({"x", "y", "z", "rx", "ry", "rz"}); }

struct Records {
  Eigen::MatrixXd u, y;  // N x 6: x_target (the Cartesian command), x_meas
};

Records read_timeseries(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(fmt::format("marths sysid: cannot read {}", file.string()));
  std::string header;
  std::getline(in, header);
  std::vector<std::string> cols;
  {
    std::stringstream ss(header);
    for (std::string c; std::getline(ss, c, ',');) cols.push_back(c);
  }
  auto index = [&](const std::string& name) {
    for (std::size_t k = 0; k < cols.size(); ++k)
      if (cols[k] == name) return static_cast<int>(k);
    throw std::runtime_error(fmt::format("marths sysid: {} has no column {}", file.string(), name));
  };
  int iu[6], iy[6];
  for (int d = 0; d < 6; ++d) {
    iu[d] = index(fmt::format("x_target_{}", d));
    iy[d] = index(fmt::format("x_meas_{}", d));
  }
  std::vector<std::array<double, 12>> rows;
  std::vector<double> v(cols.size());
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::size_t k = 0;
    for (std::string c; std::getline(ss, c, ',') && k < v.size(); ++k) v[k] = std::stod(c);
    if (k != v.size()) {
      throw std::runtime_error(fmt::format("marths sysid: {} line {} has {} of {} columns", file.string(),
                                           rows.size() + 2, k, v.size()));
    }
    std::array<double, 12> r{};
    for (int d = 0; d < 6; ++d) {
      r[d] = v[iu[d]];
      r[6 + d] = v[iy[d]];
    }
    rows.push_back(r);
  }
  Records rec;
  rec.u.resize(static_cast<Eigen::Index>(rows.size()), 6);
  rec.y.resize(static_cast<Eigen::Index>(rows.size()), 6);
  for (std::size_t k = 0; k < rows.size(); ++k)
    for (int d = 0; d < 6; ++d) {
      rec.u(static_cast<Eigen::Index>(k), d) = rows[k][d];
      rec.y(static_cast<Eigen::Index>(k), d) = rows[k][6 + d];
    }
  return rec;
}

double unwrap_step(double prev, double next) {
  while (next - prev > std::numbers::pi) next -= 2.0 * std::numbers::pi;
  while (next - prev < -std::numbers::pi) next += 2.0 * std::numbers::pi;
  return next;
}

// Phase (rad, unwrapped from the lowest line up) of the measured entry at
// f, linearly interpolated between lines.
double measured_phase(const sysid::FrfEstimate& e, int i, int j, double f, std::size_t first) {
  double ph = std::arg(e.h[first](i, j));
  double prev_ph = ph;
  for (std::size_t l = first + 1; l < e.f.size(); ++l) {
    const double next = unwrap_step(ph, std::arg(e.h[l](i, j)));
    if (e.f[l] >= f) {
      const double s = (f - e.f[l - 1]) / (e.f[l] - e.f[l - 1]);
      return prev_ph + s * (next - prev_ph);
    }
    prev_ph = next;
    ph = next;
  }
  return ph;
}

double fitted_phase(const sysid::MimoModel& m, int i, int j, double f) {
  double ph = std::arg(m.entry(i, j, 1e-4));
  const int steps = std::max(10, static_cast<int>(f / 0.01));
  for (int k = 1; k <= steps; ++k) ph = unwrap_step(ph, std::arg(m.entry(i, j, f * k / steps)));
  return ph;
}

cd measured_at(const sysid::FrfEstimate& e, int i, int j, double f) {
  for (std::size_t l = 1; l < e.f.size(); ++l) {
    if (e.f[l] >= f) {
      const double s = (f - e.f[l - 1]) / (e.f[l] - e.f[l - 1]);
      return (1.0 - s) * e.h[l - 1](i, j) + s * e.h[l](i, j);
    }
  }
  return {NAN, NAN};
}

std::filesystem::path find_plot_script() {
  const std::filesystem::path exe_dir = std::filesystem::read_symlink("/proc/self/exe").parent_path();
  std::vector<std::filesystem::path> candidates{exe_dir / "sysid_plots.py", exe_dir / "../share/marths/sysid_plots.py"};
#ifdef MARTHS_SYSID_PLOT_SCRIPT
  candidates.emplace_back(MARTHS_SYSID_PLOT_SCRIPT);
#endif
  for (const auto& c : candidates)
    if (std::filesystem::exists(c)) return std::filesystem::weakly_canonical(c);
  throw std::runtime_error("marths sysid: cannot find sysid_plots.py (beside the binary, ../share/marths, or the source tree)");
}

int run_python(const std::string& python, const std::filesystem::path& script, const std::filesystem::path& dir) {
  std::vector<std::string> args{python, script.string(), dir.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ);
  if (rc != 0) throw std::runtime_error(fmt::format("marths sysid: cannot start {}: {}", python, std::strerror(rc)));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error(fmt::format("marths sysid: waitpid: {}", std::strerror(errno)));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

int sysid(const SysidOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count(); };
  const TestDefinition t = load_test(o.test, o.sets);
  if (t.time_scale != 1.0) {
    throw ConfigError(fmt::format("{}: rates.time_scale {:g}: marths sysid identifies the loop in real time scale (1)",
                                  t.file.string(), t.time_scale));
  }
  for (int d = 0; d < 6; ++d) {
    if (!(t.sysid.rms[d] > 0.0)) {
      throw ConfigError(fmt::format("{}: sysid.rms[{}] ({}) is {:g}: every DOF must be excited for a 6x6 H1 estimate",
                                    t.file.string(), d, kDof[d], t.sysid.rms[d]));
    }
  }
  const sysid::Excitation ex = sysid::make_excitation(sysid::excitation_params(t));
  sysid::check_limits(ex, t);
  const double fs = t.sim_rate_hz;
  sysid::WelchOptions wo;
  wo.segment = static_cast<int>(std::lround(t.sysid.segment_s * fs));
  wo.overlap = wo.segment / 2;
  if (static_cast<std::size_t>(wo.segment) * 3 > ex.x.size()) {
    throw ConfigError(fmt::format("{}: sysid.segment {:g} s: the {:g} s excitation must hold at least three segments",
                                  t.file.string(), t.sysid.segment_s, t.sysid.duration_s));
  }
  std::filesystem::create_directories(o.out);
  fmt::print("marths sysid: {} s of band-limited random motion, {:g}-{:g} Hz, {} steps at {:g} Hz\n",
             t.sysid.duration_s, t.sysid.band_low_hz, t.sysid.band_high_hz, ex.x.size(), fs);
  std::fflush(stdout);

  // 1. The loop in lockstep with the excitation as Target source.
  RunOptions ro;
  ro.test = o.test;
  ro.out = o.out / "run";
  ro.mode = "lockstep";
  ro.sets = o.sets;
  ro.dds_config = o.dds_config;
  ro.progress = o.progress;
  ro.recorder = o.recorder;
  ro.source = "excite";
  const int rc = o.refit ? 0 : run(ro);
  if (rc != 0) {
    fmt::print(stderr, "marths sysid: the excitation run failed (exit {}); see {}\n", rc, ro.out.string());
    return 1;
  }
  if (!o.refit) {
    fmt::print("marths sysid: the tracking error above is the excitation's, sent uncompensated: large (about 90 % on "
               "the paper's box) and expected; the identification uses command and response as a pair\n");
  }
  const Records rec = read_timeseries(ro.out / "timeseries.csv");
  if (static_cast<std::size_t>(rec.u.rows()) != ex.x.size()) {
    throw std::runtime_error(fmt::format("marths sysid: {} has {} steps, the excitation {}",
                                         (ro.out / "timeseries.csv").string(), rec.u.rows(), ex.x.size()));
  }

  // 2. H1 with Welch averaging.
  fmt::print("marths sysid: H1 estimate, {} samples per segment (Hann, 50 % overlap) [{:.1f} s]\n", wo.segment,
             elapsed());
  std::fflush(stdout);
  const sysid::FrfEstimate est = sysid::estimate_h1(rec.u, rec.y, fs, wo);

  // 3. The parametric fit.
  sysid::FitOptions fo;
  fo.order = t.sysid.order;
  fo.f_min = std::max(t.sysid.band_low_hz, est.f[1]);
  fo.f_max = t.sysid.band_high_hz;
  fo.in_scale = Eigen::Map<const Eigen::VectorXd>(t.sysid.rms.data(), 6);
  fo.out_scale = fo.in_scale;
  fmt::print("marths sysid: {} averages; fitting order {} per output over {:g}-{:g} Hz (Ceres) [{:.1f} s]\n",
             est.averages, fo.order, fo.f_min, fo.f_max, elapsed());
  std::fflush(stdout);
  const sysid::MimoModel model = sysid::fit_mimo(est.f, est.h, est.coherence, fo);

  // Lines written: up to twice the band (the plots show the roll-off).
  std::vector<double> f_out;
  std::vector<Eigen::MatrixXcd> h_out, h_fit;
  std::vector<Eigen::VectorXd> coh_out;
  for (std::size_t l = 1; l < est.f.size() && est.f[l] <= 2.0 * fo.f_max; ++l) {
    f_out.push_back(est.f[l]);
    h_out.push_back(est.h[l]);
    coh_out.push_back(est.coherence[l]);
    h_fit.push_back(model.eval(est.f[l]));
  }
  std::vector<Eigen::MatrixXcd> h_lin;
  if (t.plant.model == "lbcb") {
    fmt::print("marths sysid: the emulator's linearised response for reference [{:.1f} s]\n", elapsed());
    h_lin = sysid::emulator_frf(t, f_out);
  }

  // Fit error per entry over the fitted band: relative RMS, and the largest
  // error in excitation-normalised units (H_ij rms_j / rms_i).
  Eigen::MatrixXd rel_err = Eigen::MatrixXd::Zero(6, 6), norm_err = Eigen::MatrixXd::Zero(6, 6);
  {
    Eigen::MatrixXd num = Eigen::MatrixXd::Zero(6, 6), den = Eigen::MatrixXd::Zero(6, 6);
    for (std::size_t l = 0; l < f_out.size(); ++l) {
      if (f_out[l] < fo.f_min || f_out[l] > fo.f_max) continue;
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
          const cd dh = h_fit[l](i, j) - h_out[l](i, j);
          num(i, j) += std::norm(dh);
          den(i, j) += std::norm(h_out[l](i, j));
          norm_err(i, j) = std::max(norm_err(i, j), std::abs(dh) * fo.in_scale(j) / fo.in_scale(i));
        }
    }
    rel_err = (num.array() / den.array()).sqrt().matrix();
  }

  // 4. model.json: what the compensator design reads.
  const sysid::StateSpace ss = model.realize();
  {
    formats::ModelFile mf;
    mf.test = t.name;
    mf.test_hash = t.hash;
    mf.order_per_output = fo.order;
    mf.model = ss;
    for (const sysid::RowModel& r : model.rows) {
      formats::ModelRow row;
      const Eigen::Index n = r.den.size();
      row.denominator.push_back(1.0);
      for (Eigen::Index k = n - 1; k >= 0; --k) row.denominator.push_back(r.den(k));
      for (Eigen::Index jj = 0; jj < r.num.rows(); ++jj) {
        std::vector<double> num;
        for (Eigen::Index k = n - 1; k >= 0; --k) num.push_back(r.num(jj, k));
        row.numerators.push_back(num);
      }
      for (Eigen::Index k = 0; k < r.poles.size(); ++k) row.poles.push_back(r.poles(k));
      row.ceres_iterations = r.iterations;
      row.cost_initial = r.initial_cost;
      row.cost_final = r.final_cost;
      mf.rows.push_back(row);
    }
    mf.fit.band_low_hz = fo.f_min;
    mf.fit.band_high_hz = fo.f_max;
    mf.fit.lines = static_cast<int>(
        std::count_if(est.f.begin(), est.f.end(), [&](double f) { return f >= fo.f_min && f <= fo.f_max; }));
    mf.fit.sample_rate_hz = fs;
    mf.fit.control_rate_hz = t.control_rate_hz;
    mf.fit.segment_samples = est.segment;
    mf.fit.averages = est.averages;
    for (int d = 0; d < 6; ++d) mf.fit.excitation_rms[static_cast<std::size_t>(d)] = t.sysid.rms[d];
    mf.fit.relative_rms_error = rel_err;
    mf.fit.max_normalised_error = norm_err;
    formats::write_model_file(o.out / "model.json", mf);
  }

  // 5. frf.json: measured, fitted and (emulator) linearised responses.
  {
    Json j;
    j["fs_hz"] = number(fs);
    j["segment"] = est.segment;
    j["overlap"] = est.overlap;
    j["averages"] = est.averages;
    j["band_hz"] = Json::array({number(fo.f_min), number(fo.f_max)});
    j["dof"] = jdof();
    j["units"] = "H[line][i][j]: output i (x_meas) per input j (x_cmd), SI (m, rad)";
    Json rms = Json::array();
    for (int d = 0; d < 6; ++d) rms.push_back(number(t.sysid.rms[d]));
    j["excitation_rms"] = rms;
    j["timeseries"] = std::filesystem::absolute(ro.out / "timeseries.csv").string();
    Json f_hz = Json::array(), coh = Json::array();
    for (double f : f_out) f_hz.push_back(number(f));
    for (const Eigen::VectorXd& c : coh_out) {
      Json row = Json::array();
      for (Eigen::Index i = 0; i < 6; ++i) row.push_back(number(c(i)));
      coh.push_back(row);
    }
    j["f_hz"] = f_hz;
    j["coherence"] = coh;
    j["measured"] = {{"re", jcomplex_lines(h_out, false)}, {"im", jcomplex_lines(h_out, true)}};
    j["fitted"] = {{"re", jcomplex_lines(h_fit, false)}, {"im", jcomplex_lines(h_fit, true)}};
    j["emulator_linearised"] =
        h_lin.empty() ? Json(nullptr) : Json{{"re", jcomplex_lines(h_lin, false)}, {"im", jcomplex_lines(h_lin, true)}};
    formats::write_json(o.out / "frf.json", j);
  }

  // 6. summary.json.
  const Eigen::MatrixXcd dc = model.eval(0.0);
  const double probe[4] = {1.0, 5.0, 10.0, 20.0};
  std::size_t first = 1;
  while (first < est.f.size() && est.f[first] < fo.f_min) ++first;
  Json peaks = Json::array();
  double worst = 0.0;
  std::string worst_at;
  for (int i = 0; i < 6; ++i)
    for (int jj = 0; jj < 6; ++jj) {
      if (i == jj) continue;
      double peak = 0.0, at = 0.0;
      for (std::size_t l = 0; l < f_out.size(); ++l) {
        if (f_out[l] < fo.f_min || f_out[l] > fo.f_max) continue;
        if (std::abs(h_out[l](i, jj)) > peak) {
          peak = std::abs(h_out[l](i, jj));
          at = f_out[l];
        }
      }
      const double normalised = peak * fo.in_scale(jj) / fo.in_scale(i);
      if (normalised > worst) {
        worst = normalised;
        worst_at = fmt::format("{} from {}", kDof[i], kDof[jj]);
      }
      peaks.push_back({{"output", kDof[i]}, {"input", kDof[jj]}, {"peak", number(peak)},
                       {"unit", fmt::format("{}/{}", unit_of(i), unit_of(jj))}, {"f_hz", number(at)},
                       {"normalised", number(normalised)}});
    }
  {
    Json j;
    j["test"] = t.name;
    j["result"] = "identified";
    j["dof"] = jdof();
    j["band_hz"] = Json::array({number(fo.f_min), number(fo.f_max)});
    j["averages"] = est.averages;
    j["order_per_output"] = fo.order;
    j["dc_gain"] = jmatrix(Eigen::MatrixXd(dc.real()));
    j["dc_gain_note"] = "the fitted model at 0 Hz, output i per input j, SI";
    Json diagonal = Json::array();
    for (int i = 0; i < 6; ++i) {
      Json ph_m, ph_f, mag_m;
      for (int q = 0; q < 4; ++q) {
        const std::string key = fmt::format("{:g}", probe[q]);
        ph_m[key] = number(measured_phase(est, i, i, probe[q], first) * 180.0 / std::numbers::pi);
        ph_f[key] = number(fitted_phase(model, i, i, probe[q]) * 180.0 / std::numbers::pi);
        mag_m[key] = number(std::abs(measured_at(est, i, i, probe[q])));
      }
      const double delay_m = -measured_phase(est, i, i, 1.0, first) / (2.0 * std::numbers::pi) * 1e3;
      const double delay_f = -fitted_phase(model, i, i, 1.0) / (2.0 * std::numbers::pi) * 1e3;
      double min_coh = 1.0;
      for (std::size_t l = 0; l < f_out.size(); ++l)
        if (f_out[l] >= fo.f_min && f_out[l] <= fo.f_max) min_coh = std::min(min_coh, coh_out[l](i));
      diagonal.push_back({{"dof", kDof[i]}, {"dc_gain", number(dc(i, i).real())}, {"magnitude", mag_m},
                          {"phase_deg", ph_m}, {"phase_deg_fitted", ph_f}, {"equivalent_delay_ms", number(delay_m)},
                          {"equivalent_delay_ms_fitted", number(delay_f)},
                          {"fit_relative_rms_error", number(rel_err(i, i))},
                          {"min_coherence_in_band", number(min_coh)}});
    }
    j["diagonal"] = diagonal;
    j["equivalent_delay_note"] = "-phase(1 Hz) / (2 pi 1 Hz) of each diagonal entry";
    j["peak_off_diagonal"] = peaks;
    j["peak_off_diagonal_normalised"] = {
        {"value", number(worst)}, {"entry", worst_at}, {"note", "max over the band of |H_ij| rms_j / rms_i"}};
    j["fit_max_normalised_error"] = number(norm_err.maxCoeff());
    j["files"] = {{"model", "model.json"}, {"frf", "frf.json"}, {"run", "run"}};
    formats::write_json(o.out / "summary.json", j);
  }

  // 7. Print the headline.
  fmt::print("marths sysid: {} [{:.1f} s]\n", (o.out / "summary.json").string(), elapsed());
  for (int i = 0; i < 6; ++i) {
    fmt::print("  {:>2}: DC gain {:.4f}, phase {:.1f} / {:.1f} / {:.1f} / {:.1f} deg at 1/5/10/20 Hz, delay {:.2f} ms, "
               "fit error {:.2f} %\n",
               kDof[i], dc(i, i).real(), measured_phase(est, i, i, 1.0, first) * 180 / std::numbers::pi,
               measured_phase(est, i, i, 5.0, first) * 180 / std::numbers::pi,
               measured_phase(est, i, i, 10.0, first) * 180 / std::numbers::pi,
               measured_phase(est, i, i, 20.0, first) * 180 / std::numbers::pi,
               -measured_phase(est, i, i, 1.0, first) / (2 * std::numbers::pi) * 1e3, 100.0 * rel_err(i, i));
  }
  fmt::print("  peak off-diagonal coupling {:.4f} (normalised, {})\n", worst, worst_at);

  std::fflush(stdout);
  if (o.plots) {
    const int prc = run_python(o.python, find_plot_script(), o.out);
    if (prc != 0) {
      fmt::print(stderr, "marths sysid: the plot script failed (exit {})\n", prc);
      return 1;
    }
  }
  return 0;
}

}  // namespace marths::launcher
