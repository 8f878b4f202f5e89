// A small RAII layer over the Cyclone DDS C API.
//
// Ownership is one tree, as in DDS itself: deleting a participant deletes its
// topics, readers, writers and waitsets. Each wrapper owns one handle and
// deletes it in its destructor; handles of children are deleted first because
// C++ destroys members in reverse order of declaration.
//
// Every return code is checked; a failure throws DdsError naming the call and
// the text of dds_strretcode. Methods marked "real-time safe" neither throw nor
// allocate: they return a bool or a count instead.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include <dds/dds.h>

namespace marths::dds {

struct DdsError : std::runtime_error {
  DdsError(const std::string& call, dds_return_t rc);
  dds_return_t code;
};

// Throws DdsError if rc < 0; returns rc otherwise.
dds_return_t check(dds_return_t rc, const char* call);

// Owns one DDS entity handle.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) : handle_(handle) {}
  ~Entity() { reset(); }
  Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}
  Entity& operator=(Entity&& other) noexcept {
    if (this != &other) {
      reset();
      handle_ = std::exchange(other.handle_, 0);
    }
    return *this;
  }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;

  dds_entity_t handle() const noexcept { return handle_; }
  explicit operator bool() const noexcept { return handle_ > 0; }
  void reset() noexcept;

 private:
  dds_entity_t handle_ = 0;
};

// Owns a dds_qos_t. Built, applied, freed in three visible steps.
class Qos {
 public:
  Qos() : qos_(dds_create_qos()) {}
  ~Qos() { dds_delete_qos(qos_); }
  Qos(const Qos& other) : qos_(dds_create_qos()) { dds_copy_qos(qos_, other.qos_); }
  Qos& operator=(const Qos& other) {
    if (this != &other) dds_copy_qos(qos_, other.qos_);
    return *this;
  }
  dds_qos_t* get() const noexcept { return qos_; }

 private:
  dds_qos_t* qos_;
};

// The DDS domain with an explicit configuration. Cyclone otherwise reads
// CYCLONEDDS_URI; marths makes the choice visible: `config_xml` empty means
// "use CYCLONEDDS_URI or Cyclone's defaults".
class Domain {
 public:
  Domain(dds_domainid_t id, const std::string& config_xml);
  dds_domainid_t id() const noexcept { return id_; }

 private:
  dds_domainid_t id_;
  Entity domain_;
};

class Participant {
 public:
  explicit Participant(dds_domainid_t domain, const Qos* qos = nullptr);
  dds_entity_t handle() const noexcept { return entity_.handle(); }

 private:
  Entity entity_;
};

// Maps an IDL type to its descriptor; specialised in topics.hpp.
template <typename T>
struct TopicTraits;

template <typename T>
class Topic {
 public:
  Topic(const Participant& participant, const std::string& name, const Qos* qos = nullptr)
      : name_(name),
        entity_(check(dds_create_topic(participant.handle(), TopicTraits<T>::descriptor(),
                                       name.c_str(), qos ? qos->get() : nullptr, nullptr),
                      "dds_create_topic")) {}
  dds_entity_t handle() const noexcept { return entity_.handle(); }
  const std::string& name() const noexcept { return name_; }

 private:
  std::string name_;
  Entity entity_;
};

// Snapshot of the QoS statuses of one endpoint (cumulative counts).
struct EndpointStatus {
  std::uint32_t deadline_missed = 0;
  std::uint32_t samples_lost = 0;
  std::uint32_t samples_rejected = 0;
  std::uint32_t matched = 0;
};

class WriterBase {
 public:
  WriterBase(dds_entity_t participant, dds_entity_t topic, const Qos& qos, std::string topic_name);
  dds_entity_t handle() const noexcept { return entity_.handle(); }
  const std::string& topic_name() const noexcept { return topic_name_; }
  // Offered deadline missed and publication matched; not real-time safe
  // (it is cheap, but it throws on a deleted entity).
  EndpointStatus status() const;
  std::uint32_t matched() const;

 protected:
  std::string topic_name_;
  Entity entity_;
};

template <typename T>
class Writer : public WriterBase {
 public:
  Writer(const Participant& participant, const Topic<T>& topic, const Qos& qos)
      : WriterBase(participant.handle(), topic.handle(), qos, topic.name()) {}

  // Real-time safe: returns false if DDS refused the sample.
  bool write(const T& sample) noexcept { return dds_write(entity_.handle(), &sample) >= 0; }
  // Unregistering before going away stops deadline events firing at readers
  // for an instance whose writer has left (Cyclone 0.10 keeps them going).
  void unregister(const T& sample) noexcept { (void)dds_unregister_instance(entity_.handle(), &sample); }
  void dispose(const T& sample) noexcept { (void)dds_dispose(entity_.handle(), &sample); }
};

class ReaderBase {
 public:
  ReaderBase(dds_entity_t participant, dds_entity_t topic, const Qos& qos, std::string topic_name);
  dds_entity_t handle() const noexcept { return entity_.handle(); }
  const std::string& topic_name() const noexcept { return topic_name_; }
  // Requested deadline missed, sample lost and rejected, subscription matched.
  EndpointStatus status() const;
  std::uint32_t matched() const;
  // Matched writers whose liveliness lease is current. Real-time safe: -1 if
  // the status cannot be read. A peer killed without a goodbye drops out of
  // this count when its lease expires (qos.lease), which is how a service
  // tells "slow" from "gone".
  int alive_writers() const noexcept;

 protected:
  std::string topic_name_;
  Entity entity_;
};

template <typename T>
class Reader : public ReaderBase {
 public:
  Reader(const Participant& participant, const Topic<T>& topic, const Qos& qos)
      : ReaderBase(participant.handle(), topic.handle(), qos, topic.name()) {}

  // Real-time safe: takes one sample with valid data into `out` (copied into
  // the caller's buffer, no loan). Samples without data (dispose/unregister
  // notifications) are taken and skipped. Returns false when none is there.
  bool take(T& out, dds_sample_info_t* info_out = nullptr) noexcept {
    for (;;) {
      void* buf[1] = {&out};
      dds_sample_info_t info;
      const dds_return_t n = dds_take(entity_.handle(), buf, &info, 1, 1);
      if (n <= 0) return false;
      if (info.valid_data) {
        if (info_out) *info_out = info;
        return true;
      }
    }
  }
  // Real-time safe: takes everything there, keeping the newest valid sample.
  // Returns the number of valid samples taken.
  int take_latest(T& out) noexcept {
    int count = 0;
    T tmp;
    while (take(tmp)) {
      out = tmp;
      ++count;
    }
    return count;
  }
};

// Blocks on data available on one or more readers, with a timeout.
class WaitSet {
 public:
  explicit WaitSet(const Participant& participant);
  // The condition stays attached for the WaitSet's life.
  void attach(const ReaderBase& reader);
  // Returns the number of triggered conditions (0 on timeout). Real-time safe.
  int wait(dds_duration_t timeout) noexcept;

 private:
  Entity waitset_;
  Entity conditions_[8];
  int n_conditions_ = 0;
};

}  // namespace marths::dds
