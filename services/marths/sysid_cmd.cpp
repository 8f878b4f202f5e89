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

std::string jnum(double v) { return std::isfinite(v) ? fmt::format("{:.10g}", v) : "null"; }

std::string jstr(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      o += fmt::format("\\u{:04x}", static_cast<int>(c));
      continue;
    }
    o += c;
  }
  return o + "\"";
}

template <typename F>
std::string jarray(std::size_t n, F item) {
  std::string o = "[";
  for (std::size_t k = 0; k < n; ++k) o += (k ? ", " : "") + item(k);
  return o + "]";
}

std::string jmatrix(const Eigen::MatrixXd& m) {
  return jarray(static_cast<std::size_t>(m.rows()), [&](std::size_t r) {
    return jarray(static_cast<std::size_t>(m.cols()),
                  [&](std::size_t c) { return jnum(m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c))); });
  });
}

// [line][i][j] of the real or imaginary part.
std::string jcomplex_lines(const std::vector<Eigen::MatrixXcd>& h, bool imag) {
  return jarray(h.size(), [&](std::size_t l) {
    const Eigen::MatrixXd part = imag ? Eigen::MatrixXd(h[l].imag()) : Eigen::MatrixXd(h[l].real());
    return jmatrix(part);
  });
}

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

void write_file(const std::filesystem::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
  if (!f) throw std::runtime_error(fmt::format("marths sysid: cannot write {}", p.string()));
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
    std::string j = "{\n";
    j += "  \"description\": \"MIMO model of the loading assembly, Cartesian command x_cmd (the controller's input "
         "before inverse kinematics) to measured Cartesian pose x_meas (string pots, forward kinematics); identified "
         "by marths sysid\",\n";
    j += fmt::format("  \"test\": {},\n  \"test_hash\": \"{:016x}\",\n", jstr(t.name), t.hash);
    j += "  \"form\": \"continuous-time state space: dx/dt = A x + B u, y = C x + D u; time in s\",\n";
    j += "  \"sampling_note\": \"fitted to data sampled at the simulation rate: u = Target x(k) (the controller "
         "interpolates it linearly at the control rate and holds each command one control period), y = x_meas(k) "
         "(the DAQ scan after the command of the step's last tick); the model therefore includes that "
         "interpolation and hold within the fitted band. A companion-form realisation: balance it before "
         "Riccati solves\",\n";
    j += "  \"inputs\": " + jarray(6, [](std::size_t d) {
      return fmt::format("{{\"name\": \"x_cmd_{}\", \"unit\": \"{}\"}}", kDof[d], unit_of(static_cast<int>(d)));
    }) + ",\n";
    j += "  \"outputs\": " + jarray(6, [](std::size_t d) {
      return fmt::format("{{\"name\": \"x_meas_{}\", \"unit\": \"{}\"}}", kDof[d], unit_of(static_cast<int>(d)));
    }) + ",\n";
    j += fmt::format("  \"order_per_output\": {},\n  \"states\": {},\n", fo.order, ss.a.rows());
    j += "  \"state_description\": \"per output i, an observable canonical block of order_per_output states "
         "(blocks in output order); y_i is the first state of block i\",\n";
    j += "  \"A\": " + jmatrix(ss.a) + ",\n  \"B\": " + jmatrix(ss.b) + ",\n  \"C\": " + jmatrix(ss.c) +
         ",\n  \"D\": " + jmatrix(ss.d) + ",\n";
    j += "  \"transfer_function\": {\"form\": \"H_ij(s) = N_ij(s) / D_i(s), coefficients in descending powers of s\", "
         "\"rows\": " +
         jarray(6, [&](std::size_t i) {
           const sysid::RowModel& r = model.rows[i];
           const Eigen::Index n = r.den.size();
           std::string den = "[1";
           for (Eigen::Index k = n - 1; k >= 0; --k) den += ", " + jnum(r.den(k));
           den += "]";
           const std::string nums = jarray(6, [&](std::size_t jj) {
             return jarray(static_cast<std::size_t>(n), [&](std::size_t k) {
               return jnum(r.num(static_cast<Eigen::Index>(jj), n - 1 - static_cast<Eigen::Index>(k)));
             });
           });
           const std::string poles = jarray(static_cast<std::size_t>(r.poles.size()), [&](std::size_t k) {
             return fmt::format("[{}, {}]", jnum(r.poles(static_cast<Eigen::Index>(k)).real()),
                                jnum(r.poles(static_cast<Eigen::Index>(k)).imag()));
           });
           return fmt::format("\n    {{\"output\": \"x_meas_{}\", \"denominator\": {}, \"numerators\": {}, "
                              "\"poles\": {}, \"ceres_iterations\": {}, \"cost_initial\": {}, \"cost_final\": {}}}",
                              kDof[i], den, nums, poles, r.iterations, jnum(r.initial_cost), jnum(r.final_cost));
         }) +
         "},\n";
    j += fmt::format(
        "  \"fit\": {{\"band_hz\": [{}, {}], \"lines\": {}, \"sample_rate_hz\": {}, \"control_rate_hz\": {}, "
        "\"segment_samples\": {}, \"averages\": {}, \"weighting\": \"coherence gamma^2/(1-gamma^2) of the output, "
        "entries scaled by rms_in_j/rms_in_i\", \"excitation_rms\": {},\n"
        "    \"relative_rms_error\": {},\n    \"max_normalised_error\": {}}}\n",
        jnum(fo.f_min), jnum(fo.f_max),
        std::count_if(est.f.begin(), est.f.end(), [&](double f) { return f >= fo.f_min && f <= fo.f_max; }),
        jnum(fs), jnum(t.control_rate_hz), est.segment, est.averages,
        jarray(6, [&](std::size_t d) { return jnum(t.sysid.rms[d]); }), jmatrix(rel_err), jmatrix(norm_err));
    j += "}\n";
    write_file(o.out / "model.json", j);
  }

  // 5. frf.json: measured, fitted and (emulator) linearised responses.
  {
    std::string j = "{\n";
    j += fmt::format("  \"fs_hz\": {},\n  \"segment\": {},\n  \"overlap\": {},\n  \"averages\": {},\n", jnum(fs),
                     est.segment, est.overlap, est.averages);
    j += fmt::format("  \"band_hz\": [{}, {}],\n", jnum(fo.f_min), jnum(fo.f_max));
    j += "  \"dof\": [\"x\", \"y\", \"z\", \"rx\", \"ry\", \"rz\"],\n";
    j += "  \"units\": \"H[line][i][j]: output i (x_meas) per input j (x_cmd), SI (m, rad)\",\n";
    j += "  \"excitation_rms\": " + jarray(6, [&](std::size_t d) { return jnum(t.sysid.rms[d]); }) + ",\n";
    j += "  \"timeseries\": " + jstr(std::filesystem::absolute(ro.out / "timeseries.csv").string()) + ",\n";
    j += "  \"f_hz\": " + jarray(f_out.size(), [&](std::size_t l) { return jnum(f_out[l]); }) + ",\n";
    j += "  \"coherence\": " + jarray(coh_out.size(), [&](std::size_t l) {
      return jarray(6, [&](std::size_t i) { return jnum(coh_out[l](static_cast<Eigen::Index>(i))); });
    }) + ",\n";
    j += "  \"measured\": {\"re\": " + jcomplex_lines(h_out, false) + ",\n    \"im\": " + jcomplex_lines(h_out, true) +
         "},\n";
    j += "  \"fitted\": {\"re\": " + jcomplex_lines(h_fit, false) + ",\n    \"im\": " + jcomplex_lines(h_fit, true) +
         "},\n";
    if (h_lin.empty()) {
      j += "  \"emulator_linearised\": null\n";
    } else {
      j += "  \"emulator_linearised\": {\"re\": " + jcomplex_lines(h_lin, false) +
           ",\n    \"im\": " + jcomplex_lines(h_lin, true) + "}\n";
    }
    j += "}\n";
    write_file(o.out / "frf.json", j);
  }

  // 6. summary.json.
  const Eigen::MatrixXcd dc = model.eval(0.0);
  const double probe[4] = {1.0, 5.0, 10.0, 20.0};
  std::size_t first = 1;
  while (first < est.f.size() && est.f[first] < fo.f_min) ++first;
  std::string peaks;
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
      peaks += fmt::format("{}\n    {{\"output\": \"{}\", \"input\": \"{}\", \"peak\": {}, \"unit\": \"{}/{}\", "
                           "\"f_hz\": {}, \"normalised\": {}}}",
                           peaks.empty() ? "" : ",", kDof[i], kDof[jj], jnum(peak), unit_of(i), unit_of(jj), jnum(at),
                           jnum(normalised));
    }
  {
    std::string j = "{\n";
    j += fmt::format("  \"test\": {},\n  \"result\": \"identified\",\n", jstr(t.name));
    j += "  \"dof\": [\"x\", \"y\", \"z\", \"rx\", \"ry\", \"rz\"],\n";
    j += fmt::format("  \"band_hz\": [{}, {}],\n  \"averages\": {},\n  \"order_per_output\": {},\n", jnum(fo.f_min),
                     jnum(fo.f_max), est.averages, fo.order);
    j += "  \"dc_gain\": " + jmatrix(Eigen::MatrixXd(dc.real())) + ",\n";
    j += "  \"dc_gain_note\": \"the fitted model at 0 Hz, output i per input j, SI\",\n";
    j += "  \"diagonal\": " + jarray(6, [&](std::size_t d) {
      const int i = static_cast<int>(d);
      std::string ph_m, ph_f;
      for (int q = 0; q < 4; ++q) {
        ph_m += fmt::format("{}\"{:g}\": {}", q ? ", " : "", probe[q],
                            jnum(measured_phase(est, i, i, probe[q], first) * 180.0 / std::numbers::pi));
        ph_f += fmt::format("{}\"{:g}\": {}", q ? ", " : "", probe[q],
                            jnum(fitted_phase(model, i, i, probe[q]) * 180.0 / std::numbers::pi));
      }
      std::string mag_m;
      for (int q = 0; q < 4; ++q)
        mag_m += fmt::format("{}\"{:g}\": {}", q ? ", " : "", probe[q], jnum(std::abs(measured_at(est, i, i, probe[q]))));
      const double delay_m = -measured_phase(est, i, i, 1.0, first) / (2.0 * std::numbers::pi) * 1e3;
      const double delay_f = -fitted_phase(model, i, i, 1.0) / (2.0 * std::numbers::pi) * 1e3;
      double min_coh = 1.0;
      for (std::size_t l = 0; l < f_out.size(); ++l)
        if (f_out[l] >= fo.f_min && f_out[l] <= fo.f_max) min_coh = std::min(min_coh, coh_out[l](i));
      return fmt::format("\n    {{\"dof\": \"{}\", \"dc_gain\": {}, \"magnitude\": {{{}}}, \"phase_deg\": {{{}}}, "
                         "\"phase_deg_fitted\": {{{}}}, \"equivalent_delay_ms\": {}, \"equivalent_delay_ms_fitted\": {}, "
                         "\"fit_relative_rms_error\": {}, \"min_coherence_in_band\": {}}}",
                         kDof[i], jnum(dc(i, i).real()), mag_m, ph_m, ph_f, jnum(delay_m), jnum(delay_f),
                         jnum(rel_err(i, i)), jnum(min_coh));
    }) + ",\n";
    j += "  \"equivalent_delay_note\": \"-phase(1 Hz) / (2 pi 1 Hz) of each diagonal entry\",\n";
    j += fmt::format("  \"peak_off_diagonal\": [{}],\n", peaks);
    j += fmt::format("  \"peak_off_diagonal_normalised\": {{\"value\": {}, \"entry\": \"{}\", \"note\": \"max over "
                     "the band of |H_ij| rms_j / rms_i\"}},\n",
                     jnum(worst), worst_at);
    j += fmt::format("  \"fit_max_normalised_error\": {},\n", jnum(norm_err.maxCoeff()));
    j += fmt::format("  \"files\": {{\"model\": \"model.json\", \"frf\": \"frf.json\", \"run\": \"run\"}}\n");
    j += "}\n";
    write_file(o.out / "summary.json", j);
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
