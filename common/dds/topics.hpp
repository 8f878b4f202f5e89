// Topic names and the IDL type <-> descriptor mapping, in one place.
#pragma once

#include "common/dds/dds.hpp"
#include "marths.h"

namespace marths::dds {

#define MARTHS_TOPIC_TRAITS(type)                                                   \
  template <>                                                                       \
  struct TopicTraits<marths_##type> {                                               \
    static const dds_topic_descriptor_t* descriptor() { return &marths_##type##_desc; } \
  };

MARTHS_TOPIC_TRAITS(Target)
MARTHS_TOPIC_TRAITS(Restoring)
MARTHS_TOPIC_TRAITS(ActuatorCommand)
MARTHS_TOPIC_TRAITS(DaqSample)
MARTHS_TOPIC_TRAITS(ServiceStatus)
MARTHS_TOPIC_TRAITS(LoopBreakdown)
MARTHS_TOPIC_TRAITS(TestControl)
MARTHS_TOPIC_TRAITS(TestState)
MARTHS_TOPIC_TRAITS(Event)
MARTHS_TOPIC_TRAITS(Parameter)
MARTHS_TOPIC_TRAITS(ParameterRequest)
MARTHS_TOPIC_TRAITS(ParameterReply)
MARTHS_TOPIC_TRAITS(ReferencePose)
#undef MARTHS_TOPIC_TRAITS

}  // namespace marths::dds

namespace marths::topic {
// DDS topic names. A test is isolated by domain id and partition (the test name).
inline constexpr const char* kTarget = "marths_Target";
inline constexpr const char* kRestoring = "marths_Restoring";
inline constexpr const char* kActuatorCommand = "marths_ActuatorCommand";
inline constexpr const char* kDaqSample = "marths_DaqSample";
inline constexpr const char* kServiceStatus = "marths_ServiceStatus";
inline constexpr const char* kLoopBreakdown = "marths_LoopBreakdown";
inline constexpr const char* kTestControl = "marths_TestControl";
inline constexpr const char* kTestState = "marths_TestState";
inline constexpr const char* kEvent = "marths_Event";
inline constexpr const char* kParameter = "marths_Parameter";
inline constexpr const char* kParameterRequest = "marths_ParameterRequest";
inline constexpr const char* kParameterReply = "marths_ParameterReply";
inline constexpr const char* kReferencePose = "marths_ReferencePose";
}  // namespace marths::topic

namespace marths {
inline const char* state_name(marths_ServiceState s) {
  static const char* names[] = {"starting", "ready", "running", "held", "done", "failed"};
  return (s >= 0 && s <= 5) ? names[s] : "?";
}
}  // namespace marths
