#include "services/marths/param_client.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "common/clock.hpp"
#include "common/dds/node.hpp"
#include "common/dds/qos.hpp"

namespace marths::launcher {

ParamClient::ParamClient(const dds::Participant& pp, const TestDefinition& t)
    : t_(t),
      param_topic_(pp, topic::kParameter),
      request_topic_(pp, topic::kParameterRequest),
      reply_topic_(pp, topic::kParameterReply),
      param_reader_(pp, param_topic_, qos::state(t.name)),
      reply_reader_(pp, reply_topic_, qos::request(t.name)),
      request_writer_(pp, request_topic_, qos::request(t.name)) {}

const std::map<std::string, marths_Parameter>& ParamClient::poll() {
  marths_Parameter p;
  while (param_reader_.take(p)) {
    if (p.test_hash != t_.hash) continue;  // another definition's (named apart only by its hash)
    params_[p.name] = p;
  }
  marths_ParameterReply r;
  while (reply_reader_.take(r)) {
    replies_[r.seq] = r;
    while (replies_.size() > 256) replies_.erase(replies_.begin());
  }
  return params_;
}

bool ParamClient::connected() const { return request_writer_.matched() > 0 && reply_reader_.matched() > 0; }

std::uint32_t ParamClient::send(const std::string& name, double value) {
  marths_ParameterRequest r{};
  copy_bounded(r.test, t_.name);
  r.seq = std::max(last_seq_ + 1, static_cast<std::uint32_t>(wall_ns() / 1000000));
  last_seq_ = r.seq;
  r.test_hash = t_.hash;
  copy_bounded(r.name, name);
  r.value = value;
  r.send_time_ns = wall_ns();
  if (!request_writer_.write(r)) throw std::runtime_error("writing ParameterRequest failed");
  return r.seq;
}

std::optional<marths_ParameterReply> ParamClient::reply(std::uint32_t seq) {
  poll();
  auto it = replies_.find(seq);
  if (it == replies_.end()) return std::nullopt;
  return it->second;
}

const char* when_text(marths_ParameterWhen w) {
  switch (w) {
    case marths_PARAM_ANY_TIME: return "any time";
    case marths_PARAM_AT_REST: return "at rest";
    case marths_PARAM_LOWER_ANY_TIME: return "lowered any time, raised at rest";
  }
  return "?";
}

std::string format_parameter(const marths_Parameter& p) {
  std::string s = fmt::format("{} {:g} {} {}{:g}, {:g}] {}", p.name, p.value, p.unit, p.min_exclusive ? "(" : "[",
                              p.min, p.max, when_text(p.when));
  if (p.ramp_s > 0) s += fmt::format(", ramped over {:g} s", p.ramp_s);
  if (p.change_seq != 0) s += fmt::format("; was {:g} until step {}", p.previous, p.step);
  return s;
}

double parse_parameter_value(const std::string& text) {
  if (text == "on" || text == "true") return 1.0;
  if (text == "off" || text == "false") return 0.0;
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v))
    throw std::invalid_argument(fmt::format("value '{}' is not a number (SI units) nor on/off", text));
  return v;
}

}  // namespace marths::launcher
