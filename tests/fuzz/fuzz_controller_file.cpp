// The controller file (common/formats/controller_file): marths design's
// output as the controller loads it (controller.model), and the controller's
// blocks made from it. Handled: finite feedforward and feedback matrices of
// the documented sizes, or std::runtime_error naming the file.
#include "common/formats/controller_file.hpp"
#include "services/controller/compensator.hpp"
#include "services/controller/feedback.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("controller.json", data, size);
  try {
    const formats::ControllerFile c = formats::read_controller_file(file);
    formats::check_feedforward(c.feedforward, "accepted feedforward");
    if (c.feedback) {
      const formats::FeedbackGains& g = *c.feedback;
      fuzz::require(std::isfinite(g.dt) && g.dt > 0.0, "feedback.dt");
      fuzz::require(g.ad.allFinite() && g.bd.allFinite() && g.c.allFinite() && g.kx.allFinite() &&
                        g.kz.allFinite() && g.m.allFinite(),
                    "non-finite feedback gains accepted");
    }
  } catch (const std::runtime_error& e) {
    fuzz::require_names(e, file);
  }
  // What the controller's configure step does with controller.model.
  for (const char* mode : {"feedforward", "ff+fb"}) {
    try {
      (void)controller::make_compensator(mode, file, 1.0 / 1024.0, 50.0);
      (void)controller::make_feedback(mode, file, 1.0 / 4096.0);
    } catch (const std::runtime_error& e) {
      fuzz::require_names(e, file);
    } catch (const std::invalid_argument& e) {
      fuzz::require_names(e, file);
    }
  }
  return 0;
}
