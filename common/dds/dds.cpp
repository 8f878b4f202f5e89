#include "common/dds/dds.hpp"

#include <fmt/format.h>

namespace marths::dds {

DdsError::DdsError(const std::string& call, dds_return_t rc)
    : std::runtime_error(fmt::format("{} failed: {} ({})", call, dds_strretcode(rc), rc)), code(rc) {}

dds_return_t check(dds_return_t rc, const char* call) {
  if (rc < 0) throw DdsError(call, rc);
  return rc;
}

void Entity::reset() noexcept {
  if (handle_ > 0) (void)dds_delete(handle_);
  handle_ = 0;
}

Domain::Domain(dds_domainid_t id, const std::string& config_xml) : id_(id) {
  if (!config_xml.empty()) {
    domain_ = Entity(check(dds_create_domain(id, config_xml.c_str()), "dds_create_domain"));
  }
}

Participant::Participant(dds_domainid_t domain, const Qos* qos)
    : entity_(check(dds_create_participant(domain, qos ? qos->get() : nullptr, nullptr),
                    "dds_create_participant")) {}

WriterBase::WriterBase(dds_entity_t participant, dds_entity_t topic, const Qos& qos,
                       std::string topic_name)
    : topic_name_(std::move(topic_name)),
      entity_(check(dds_create_writer(participant, topic, qos.get(), nullptr),
                    ("dds_create_writer(" + topic_name_ + ")").c_str())) {}

std::uint32_t WriterBase::matched() const {
  dds_publication_matched_status_t pm;
  check(dds_get_publication_matched_status(entity_.handle(), &pm),
        "dds_get_publication_matched_status");
  return pm.current_count;
}

EndpointStatus WriterBase::status() const {
  EndpointStatus s;
  dds_offered_deadline_missed_status_t dm;
  check(dds_get_offered_deadline_missed_status(entity_.handle(), &dm),
        "dds_get_offered_deadline_missed_status");
  s.deadline_missed = dm.total_count;
  s.matched = matched();
  return s;
}

ReaderBase::ReaderBase(dds_entity_t participant, dds_entity_t topic, const Qos& qos,
                       std::string topic_name)
    : topic_name_(std::move(topic_name)),
      entity_(check(dds_create_reader(participant, topic, qos.get(), nullptr),
                    ("dds_create_reader(" + topic_name_ + ")").c_str())) {}

std::uint32_t ReaderBase::matched() const {
  dds_subscription_matched_status_t sm;
  check(dds_get_subscription_matched_status(entity_.handle(), &sm),
        "dds_get_subscription_matched_status");
  return sm.current_count;
}

int ReaderBase::alive_writers() const noexcept {
  dds_liveliness_changed_status_t lc;
  if (dds_get_liveliness_changed_status(entity_.handle(), &lc) < 0) return -1;
  return static_cast<int>(lc.alive_count);
}

EndpointStatus ReaderBase::status() const {
  EndpointStatus s;
  dds_requested_deadline_missed_status_t dm;
  check(dds_get_requested_deadline_missed_status(entity_.handle(), &dm),
        "dds_get_requested_deadline_missed_status");
  s.deadline_missed = dm.total_count;
  dds_sample_lost_status_t sl;
  check(dds_get_sample_lost_status(entity_.handle(), &sl), "dds_get_sample_lost_status");
  s.samples_lost = sl.total_count;
  dds_sample_rejected_status_t sr;
  check(dds_get_sample_rejected_status(entity_.handle(), &sr), "dds_get_sample_rejected_status");
  s.samples_rejected = sr.total_count;
  s.matched = matched();
  return s;
}

WaitSet::WaitSet(const Participant& participant)
    : waitset_(check(dds_create_waitset(participant.handle()), "dds_create_waitset")) {}

void WaitSet::attach(const ReaderBase& reader) {
  if (n_conditions_ >= 8) throw std::logic_error("WaitSet: more than 8 conditions");
  Entity cond(check(dds_create_readcondition(reader.handle(), DDS_ANY_STATE),
                    "dds_create_readcondition"));
  check(dds_waitset_attach(waitset_.handle(), cond.handle(), 0), "dds_waitset_attach");
  conditions_[n_conditions_++] = std::move(cond);
}

int WaitSet::wait(dds_duration_t timeout) noexcept {
  const dds_return_t n = dds_waitset_wait(waitset_.handle(), nullptr, 0, timeout);
  return n < 0 ? 0 : static_cast<int>(n);
}

}  // namespace marths::dds
