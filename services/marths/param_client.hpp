// The operator's side of the parameter topics (idl/marths.idl: Parameter,
// ParameterRequest, ParameterReply), shared by `marths ctl get|set` and the
// dashboard: the parameters the services publish, and requests to change
// one, answered by the service that owns it.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "common/config.hpp"
#include "common/dds/dds.hpp"
#include "common/dds/topics.hpp"

namespace marths::launcher {

class ParamClient {
 public:
  // On the caller's participant (of the test's domain), in the test's partition.
  ParamClient(const dds::Participant& pp, const TestDefinition& t);

  // Takes what arrived; the parameters by name (the last sample of each).
  const std::map<std::string, marths_Parameter>& poll();
  const std::map<std::string, marths_Parameter>& parameters() const { return params_; }

  // A service is there to answer: the request writer and the reply reader
  // have matched it.
  bool connected() const;

  // Sends a request; returns its seq (distinct from any earlier one of this
  // process or another's, from the wall clock).
  std::uint32_t send(const std::string& name, double value);

  // The answer to request `seq`, once it came.
  std::optional<marths_ParameterReply> reply(std::uint32_t seq);

 private:
  const TestDefinition& t_;
  dds::Topic<marths_Parameter> param_topic_;
  dds::Topic<marths_ParameterRequest> request_topic_;
  dds::Topic<marths_ParameterReply> reply_topic_;
  dds::Reader<marths_Parameter> param_reader_;
  dds::Reader<marths_ParameterReply> reply_reader_;
  dds::Writer<marths_ParameterRequest> request_writer_;
  std::map<std::string, marths_Parameter> params_;
  std::map<std::uint32_t, marths_ParameterReply> replies_;
  std::uint32_t last_seq_ = 0;
};

// One line: name, value, unit, bounds, when it may change.
std::string format_parameter(const marths_Parameter& p);

// "when it may change" in words.
const char* when_text(marths_ParameterWhen w);

// A value from the command line or the page: a number (SI), or on/off,
// true/false for a switch. Throws std::invalid_argument naming the text.
double parse_parameter_value(const std::string& text);

}  // namespace marths::launcher
