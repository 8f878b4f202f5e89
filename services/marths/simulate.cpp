#include "services/marths/simulate.hpp"

#include <array>
#include <chrono>
#include <deque>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "common/config.hpp"
#include "common/dds/node.hpp"
#include "common/formats/resolved_test.hpp"
#include "common/ground_motion.hpp"
#include "common/mode.hpp"
#include "marths.h"
#include "services/controller/controller_setup.hpp"
#include "services/marths/summary.hpp"
#include "services/numsub/numsub_model.hpp"
#include "services/plant/command_check.hpp"
#include "services/plant/emulator_hardware.hpp"

namespace marths::launcher {
namespace {

using controller::Accept;
using controller::ControllerLoop;
using controller::DaqScan;
using controller::Input;
using controller::Status;
using controller::Stop;
using controller::TargetSample;
using controller::TickOutputs;
using numsub::BoundaryState;
using numsub::StepCode;

marths_Event make_event(const char* source, marths_EventSeverity severity, const std::string& code,
                        const std::string& message, std::uint64_t step, std::uint64_t hash) {
  marths_Event e{};
  copy_bounded(e.source, source);
  e.severity = severity;
  copy_bounded(e.code, code);
  e.step = step;
  e.test_hash = hash;
  copy_bounded(e.message, message);
  return e;
}

// numsub's side: the model and the Targets it has published, not yet taken.
class Numsub {
 public:
  Numsub(const TestDefinition& t, std::vector<GroundMotion> records) : t_(t), model_(t, std::move(records)) {
    if (model_.interfaces() != 1 || model_.sites()[0] != t.site) {
      throw ConfigError(fmt::format("{}: marths simulate runs one interface at the test's site {} (this structure "
                                    "has {}); run it with marths run --mode lockstep",
                                    t.file.string(), t.site, model_.interfaces()));
    }
    if (model_.targets(boundary_) != StepCode::ok) throw std::runtime_error(model_.failure());
    publish();
  }

  // Restoring(k) of the controller: integrate to k + 1 and publish its
  // Target. An older step is skipped, as numsub skips duplicates.
  void restoring(std::uint64_t step, const Vec6& r_meas, Record& rec, std::vector<marths_Event>& events) {
    if (stopped_ || step != model_.step_index()) return;
    const std::array<Vec6, 1> r_e{r_meas};
    const StepCode code = model_.step(r_e, boundary_);
    const std::uint64_t k = model_.step_index();
    switch (code) {
      case StepCode::ok:
        publish();
        rec.add_target(last_);
        return;
      case StepCode::end_of_record:
        break;
      case StepCode::non_finite_restoring:
        failure_ = fmt::format("Restoring({}) has a non-finite value; stopping before integrating it", k);
        events.push_back(make_event("numsub", marths_SEVERITY_ERROR, "non_finite", failure_, k, t_.hash));
        break;
      case StepCode::not_converged:
        failure_ = fmt::format("step {} did not converge: {}", k, model_.failure());
        events.push_back(make_event("numsub", marths_SEVERITY_ERROR, "not_converged", failure_, k, t_.hash));
        break;
      case StepCode::failed:
        throw std::runtime_error(model_.failure());
    }
    stopped_ = true;
  }

  // The controller's drain: every Target published since the last one.
  template <typename Offer>
  void drain(Offer&& offer) {
    while (!queue_.empty()) {
      offer(queue_.front());
      queue_.pop_front();
    }
  }

  const marths_Target& last_published() const { return last_; }  // Target(0) until the first step
  const std::string& failure() const { return failure_; }

 private:
  void publish() {
    const std::uint64_t k = model_.step_index();
    marths_Target& s = last_;
    s = marths_Target{};
    s.site = t_.site;
    s.step = k;
    s.last_step = model_.last_step();
    s.t = static_cast<double>(k) * model_.dt();
    s.test_hash = t_.hash;
    for (std::size_t c = 0; c < 6; ++c) {
      s.x[c] = boundary_[0].x[c];
      s.v[c] = boundary_[0].v[c];
      s.a[c] = boundary_[0].a[c];
    }
    TargetSample ts;
    ts.target.step = k;
    ts.target.x = boundary_[0].x;
    ts.target.v = boundary_[0].v;
    ts.target.a = boundary_[0].a;
    ts.last_step = s.last_step;
    ts.t = s.t;
    ts.test_hash = t_.hash;
    queue_.push_back(ts);
  }

  const TestDefinition& t_;
  numsub::SubstructureModel model_;
  std::array<BoundaryState, 1> boundary_{};
  marths_Target last_{};
  std::deque<TargetSample> queue_;
  bool stopped_ = false;
  std::string failure_;
};

// The plant's side: the emulator behind the hardware interface, its held
// command and the scans it has published, not yet taken.
class Plant {
 public:
  explicit Plant(const TestDefinition& t) : t_(t), hw_(plant::make_emulator(t)) {
    hw_->configure();
    hw_->activate();
    scan();  // the rest state, before any command (command_tick 0)
  }
  ~Plant() { hw_->deactivate(); }
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  // One ActuatorCommand: applied unless refused, held for a period, scanned.
  void command(std::uint64_t tick, const Vec6& strokes) {
    if (stopped_) return;
    const plant::CommandCheck check = plant::check_command(t_.hash, tick, strokes.data(), t_.hash, applied_tick_);
    if (check.verdict == plant::CommandVerdict::apply) {
      held_ = strokes;
      applied_tick_ = tick;
    }
    plant::HardwareCommand c;
    c.tick = applied_tick_;
    c.stroke_cmd = held_;
    (void)hw_->write(c);
    scan();
    if (hw_->faulted() && hw_->at_rest()) stopped_ = true;  // as the plant ends its loop
  }

  std::deque<DaqScan>& scans() { return scans_; }
  bool stopped() const { return stopped_; }

 private:
  void scan() {
    plant::HardwareScan s;
    if (hw_->read(s) != plant::HardwareResult::ok) {
      stopped_ = true;  // nothing measured: nothing published
      return;
    }
    DaqScan d;
    d.tick = scan_count_++;
    d.command_tick = s.command_tick;
    d.test_hash = t_.hash;
    d.stroke = s.stroke;
    d.force = s.force;
    d.ext = s.ext;
    scans_.push_back(d);
  }

  const TestDefinition& t_;
  std::unique_ptr<plant::HardwareInterface> hw_;
  Vec6 held_{};
  std::uint64_t applied_tick_ = 0, scan_count_ = 0;
  std::deque<DaqScan> scans_;
  bool stopped_ = false;
};

}  // namespace

int simulate(const SimulateOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const TestDefinition given = load_test(o.test, o.sets);
  check_mode_allowed(given, Mode::lockstep);
  if (given.plant.backend != "emulator") {
    throw ConfigError(fmt::format("{}: plant.model {}: marths simulate runs the plant's emulator only (marths run "
                                  "--mode lockstep runs a real-time target)",
                                  given.file.string(), given.plant.backend));
  }
  if (given.numerical.source != "numsub") {
    throw ConfigError(fmt::format("{}: numerical.source {}: marths simulate runs numsub's model only",
                                  given.file.string(), given.numerical.source));
  }
  std::filesystem::create_directories(o.out);
  const std::filesystem::path resolved = std::filesystem::absolute(o.out) / "test.yaml";
  formats::write_resolved_test(resolved, given);
  // As marths run's services do: every value from the resolved copy.
  const TestDefinition t = load_test(resolved);

  std::vector<GroundMotion> records;
  for (const auto& g : t.ground_motions) records.push_back(load_ground_motion(g.file, g.scale));
  std::vector<marths_Event> events;
  Plant plant(t);
  if (t.plant.uncertainty) {
    events.push_back(make_event("plant", marths_SEVERITY_INFO, "plant_uncertainty",
                                plant::describe(plant::draw_uncertainty(t.plant.uncertainty_seed,
                                                                        plant::nominal_actuators(t),
                                                                        plant::uncertainty_sigma_of(t))),
                                0, t.hash));
  }
  Numsub numsub(t, std::move(records));
  ControllerLoop loop = controller::make_loop(t, Mode::lockstep);

  Record rec;
  rec.add_target(numsub.last_published());
  auto drain = [&] {
    numsub.drain([&](const TargetSample& s) { (void)loop.offer_target(s); });
    loop.commit_targets();
  };
  loop.apply(Input::peers_ready);
  loop.apply(Input::start);
  drain();
  loop.begin();

  std::string failure;
  DaqScan daq{};
  bool have_daq = false;
  for (;;) {
    // The scan that answers the previous command (lockstep waits for it).
    const std::uint64_t expected = loop.state().tick - 1;
    while (!plant.scans().empty()) {
      const DaqScan s = plant.scans().front();
      plant.scans().pop_front();
      if (loop.check_scan(s) != Accept::ok) continue;
      daq = s;
      have_daq = true;
    }
    if (!(have_daq && daq.command_tick >= expected) && loop.state().bad_daq == Stop::none) {
      loop.fail(Stop::peer_lost);
      failure = fmt::format("the plant gave no scan for command {} (its hardware stopped)", expected);
      break;
    }
    TickOutputs out;
    Status st = loop.read(daq, out);
    if (out.restoring) {
      marths_Restoring r{};
      r.site = t.site;
      r.step = out.restoring_step;
      r.test_hash = t.hash;
      for (std::size_t i = 0; i < 6; ++i) {
        r.x_meas[i] = out.x_meas[i];
        r.r_meas[i] = out.r_meas[i];
        r.x_cmd[i] = out.x_cmd[i];
      }
      rec.add_restoring(r);
      numsub.restoring(out.restoring_step, out.r_meas, rec, events);
    }
    if (st == Status::next) {
      drain();
      st = loop.update(out);
      if (st == Status::need_target) {
        const std::uint64_t next = loop.state().k + 1;
        drain();
        if (loop.has_target(next)) st = loop.update_waited(out);
        else if (loop.state().bad_target != Stop::none) st = loop.halt(loop.state().bad_target);
        else st = loop.halt(Stop::peer_lost);  // numsub stopped: lockstep would wait for it, then stop
      }
    }
    if (out.command) plant.command(out.command_tick, out.stroke_cmd);
    if (st == Status::at_rest) break;
  }

  const Stop why = loop.stop();
  const controller::HaltSnapshot& h = loop.state().halt;
  if (const std::optional<std::string> reason = controller::interlock_reason(t, why, h)) {
    events.push_back(make_event("controller", marths_SEVERITY_FATAL, "interlock", *reason, h.k, t.hash));
  } else if (why != Stop::done && why != Stop::none) {
    const std::string what = numsub.failure().empty() ? std::string(controller::describe(why)) : numsub.failure();
    events.push_back(make_event("controller", marths_SEVERITY_ERROR, "stopped", what, h.k, t.hash));
    if (failure.empty()) failure = what;
  }

  SummaryInput in;
  in.test = &t;
  in.mode = Mode::lockstep;
  in.mode_name = "simulate";
  in.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  in.failure = failure;
  in.events = events;
  write_timeseries(rec, o.out / "timeseries.csv");
  const Summary s = summarize(rec, in);
  write_summary_json(s, in, o.out / "summary.json");
  print_summary(s, in, std::cout);
  return failure.empty() && s.steps_completed == s.steps_planned ? 0 : 1;
}

}  // namespace marths::launcher
