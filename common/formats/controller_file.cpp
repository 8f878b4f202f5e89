#include "common/formats/controller_file.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::formats {
namespace {

const char* const kFeedforwardDescription =
    "marths design: feedforward x_cmd = sum_k G[k] d^k x_target/dt^k (k = 0..order; x, v, a from numsub, the jerk a "
    "difference of a), the series inverse of the identified model H(s) at s = 0: H(j w) G(j w) ~ I by least squares "
    "over 0..band_hz";

void check_size(const Eigen::MatrixXd& x, Eigen::Index r, Eigen::Index c, const std::string& f, const char* name) {
  if (x.rows() != r || x.cols() != c)
    throw std::runtime_error(fmt::format("{}: 'feedback.{}' is {}x{}, want {}x{}", f, name, x.rows(), x.cols(), r, c));
  if (!x.allFinite()) throw std::runtime_error(fmt::format("{}: 'feedback.{}' has non-finite entries", f, name));
}

Feedforward parse_feedforward(const Json& ffn, const std::string& f) {
  if (!ffn.is_object())
    throw std::runtime_error(fmt::format("{}: 'feedforward' must be a mapping ({})", f, shown(ffn)));
  Feedforward ff;
  ff.order = read_int(member(ffn, "order"), f, "feedforward.order");
  if (ff.order < 0 || ff.order > 3)
    throw std::runtime_error(fmt::format("{}: 'feedforward.order' {} is not in 0..3", f, ff.order));
  if (ffn.contains("band_hz")) ff.band_hz = read_number(ffn["band_hz"], f, "feedforward.band_hz");
  const Json& g = member(ffn, "G");
  if (!g.is_array() || g.size() != 4)
    throw std::runtime_error(fmt::format("{}: 'feedforward.G' must be a list of four 6x6 matrices ({})", f, shown(g)));
  for (std::size_t k = 0; k < 4; ++k) {
    const std::string field = fmt::format("feedforward.G[{}]", k);
    const Eigen::MatrixXd m = read_matrix(g[k], f, field);
    if (m.rows() != 6 || m.cols() != 6)
      throw std::runtime_error(fmt::format("{}: '{}' is {}x{}, want 6x6", f, field, m.rows(), m.cols()));
    ff.g[k] = m;
  }
  return ff;
}

FeedbackGains parse_feedback(const Json& fb, const std::string& f) {
  FeedbackGains m;
  m.dt = read_number(member(fb, "dt"), f, "feedback.dt");
  if (!(m.dt > 0.0) || !std::isfinite(m.dt))
    throw std::runtime_error(fmt::format("{}: 'feedback.dt' = {} must be positive", f, m.dt));
  m.ad = read_matrix(member(fb, "Ad"), f, "feedback.Ad");
  m.bd = read_matrix(member(fb, "Bd"), f, "feedback.Bd");
  m.c = read_matrix(member(fb, "C"), f, "feedback.C");
  m.m = read_matrix(member(fb, "M"), f, "feedback.M");
  m.kx = read_matrix(member(fb, "Kx"), f, "feedback.Kx");
  m.kz = read_matrix(member(fb, "Kz"), f, "feedback.Kz");
  const Eigen::Index n = m.ad.rows();
  check_size(m.ad, n, n, f, "Ad");
  check_size(m.bd, n, 6, f, "Bd");
  check_size(m.c, 6, n, f, "C");
  check_size(m.m, n, 6, f, "M");
  check_size(m.kx, 6, n, f, "Kx");
  check_size(m.kz, 6, 6, f, "Kz");
  if (fb.contains("Af")) {
    m.filter.af = read_matrix(member(fb, "Af"), f, "feedback.Af");
    m.filter.bf = read_matrix(member(fb, "Bf"), f, "feedback.Bf");
    m.filter.cf = read_matrix(member(fb, "Cf"), f, "feedback.Cf");
    m.filter.df = read_matrix(member(fb, "Df"), f, "feedback.Df");
    const Eigen::Index nf = m.filter.af.rows();
    check_size(m.filter.af, nf, nf, f, "Af");
    check_size(m.filter.bf, nf, 6, f, "Bf");
    check_size(m.filter.cf, 6, nf, f, "Cf");
    check_size(m.filter.df, 6, 6, f, "Df");
  } else {
    m.filter.af = Eigen::MatrixXd::Zero(0, 0);
    m.filter.bf = Eigen::MatrixXd::Zero(0, 6);
    m.filter.cf = Eigen::MatrixXd::Zero(6, 0);
    m.filter.df = Eigen::MatrixXd::Identity(6, 6);
  }
  const Json& limit = member(member(fb, "weights"), "limit");
  if (limit.is_null()) throw std::runtime_error(fmt::format("{}: 'feedback.weights.limit' missing", f));
  m.limit = read_array6(limit, f, "feedback.weights.limit", true);
  for (int i = 0; i < 6; ++i) {
    if (!(m.limit[static_cast<std::size_t>(i)] > 0.0))
      throw std::runtime_error(fmt::format("{}: 'feedback.weights.limit'[{}] = {:g} must be positive", f, i,
                                           m.limit[static_cast<std::size_t>(i)]));
  }
  return m;
}

}  // namespace

void check_feedforward(const Feedforward& ff, const std::string& what) {
  if (ff.order < 0 || ff.order > 3) throw std::runtime_error(fmt::format("{}: feedforward order {} not in 0..3", what, ff.order));
  for (std::size_t k = 0; k < 4; ++k)
    if (!ff.g[k].allFinite()) throw std::runtime_error(fmt::format("{}: 'feedforward.G[{}]' has non-finite entries", what, k));
}

void write_controller_file(const std::filesystem::path& file, const ControllerFile& c) {
  Json j;
  j["description"] = kFeedforwardDescription;
  j["source_model"] = c.source_model;
  Json g = Json::array();
  for (const Matrix6& gk : c.feedforward.g) g.push_back(matrix(gk));
  j["feedforward"] = {{"order", c.feedforward.order}, {"band_hz", number(c.feedforward.band_hz)}, {"G", g}};
  j["check"] = c.check;
  if (c.feedback) {
    const FeedbackGains& m = *c.feedback;
    Json fb;
    const Json& d = c.feedback_design;
    if (d.is_object() && d.contains("description")) fb["description"] = d["description"];
    fb["dt"] = number(m.dt);
    if (d.is_object())
      for (const auto& [k, v] : d.items())
        if (k != "description") fb[k] = v;
    if (!fb.contains("weights") || !fb["weights"].is_object()) fb["weights"] = Json::object();
    fb["weights"]["limit"] = array6(m.limit);
    fb["Ad"] = matrix(m.ad);
    fb["Bd"] = matrix(m.bd);
    fb["C"] = matrix(m.c);
    fb["M"] = matrix(m.m);
    fb["Kx"] = matrix(m.kx);
    fb["Kz"] = matrix(m.kz);
    if (m.filter.states() > 0) {
      // The roll-off, u = F v; Ad, Bd, C above are the model in series after it.
      fb["filter_states"] = m.filter.states();
      fb["Af"] = matrix(m.filter.af);
      fb["Bf"] = matrix(m.filter.bf);
      fb["Cf"] = matrix(m.filter.cf);
      fb["Df"] = matrix(m.filter.df);
    }
    j["feedback"] = fb;
  }
  if (!c.margins.is_null()) j["margins"] = c.margins;
  if (!c.emulator_check.is_null()) j["emulator_check"] = c.emulator_check;
  write_json(file, j);
}

ControllerFile read_controller_file(const std::filesystem::path& file) {
  const Json j = read_json(file);
  const std::string f = file.string();
  if (!j.is_object()) throw std::runtime_error(fmt::format("{}: not a mapping ({})", f, shown(j)));
  ControllerFile c;
  if (j.contains("source_model")) c.source_model = read_string(j["source_model"], f, "source_model");
  c.feedforward = parse_feedforward(member(j, "feedforward"), f);
  c.check = member(j, "check");
  const Json& fb = member(j, "feedback");
  if (!fb.is_null()) {
    if (!fb.is_object()) throw std::runtime_error(fmt::format("{}: 'feedback' must be a mapping ({})", f, shown(fb)));
    c.feedback = parse_feedback(fb, f);
    Json d = Json::object();
    static const char* const kGains[] = {"dt", "Ad", "Bd", "C", "M", "Kx", "Kz", "filter_states", "Af", "Bf", "Cf", "Df"};
    for (const auto& [k, v] : fb.items()) {
      bool gain = false;
      for (const char* g : kGains) gain = gain || k == g;
      if (!gain) d[k] = v;
    }
    c.feedback_design = d;
  }
  c.margins = member(j, "margins");
  c.emulator_check = member(j, "emulator_check");
  return c;
}

Feedforward read_feedforward(const std::filesystem::path& file) {
  const Json j = read_json(file);
  const std::string f = file.string();
  if (j.is_object() && j.contains("A") && !j.contains("feedforward"))
    throw std::runtime_error(fmt::format(
        "{}: a model of marths sysid, not a controller file: design its feedforward with `marths design {} --out "
        "controller.json` and give that", f, f));
  if (!j.is_object() || !j.contains("feedforward"))
    throw std::runtime_error(fmt::format("{}: not a marths design file (no 'feedforward')", f));
  Feedforward ff = parse_feedforward(j["feedforward"], f);
  check_feedforward(ff, f);
  return ff;
}

FeedbackGains read_feedback(const std::filesystem::path& file) {
  const Json j = read_json(file);
  const std::string f = file.string();
  const Json& fb = member(j, "feedback");
  if (!fb.is_object())
    throw std::runtime_error(fmt::format("{}: no 'feedback' section: design it with marths design --weights (ff+fb)", f));
  return parse_feedback(fb, f);
}

}  // namespace marths::formats
