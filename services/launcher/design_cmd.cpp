#include "services/launcher/design_cmd.hpp"

#include <fmt/format.h>

#include "services/design/feedforward.hpp"

namespace marths::launcher {

int design(const DesignOptions& o) {
  const design::StateSpace m = design::load_model(o.model);
  const design::Feedforward ff = design::design_feedforward(m, o.order, o.band_hz);
  design::write_controller(o.out, ff, std::filesystem::absolute(o.model).lexically_normal().string(), m);
  fmt::print("marths design: feedforward of order {} fitted over 0-{:g} Hz from {} ({} states)\n", ff.order, o.band_hz, o.model.string(), m.a.rows());
  fmt::print("  diagonal G0 (DC inverse): {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f}\n", ff.g[0](0, 0), ff.g[0](1, 1),
             ff.g[0](2, 2), ff.g[0](3, 3), ff.g[0](4, 4), ff.g[0](5, 5));
  fmt::print("  diagonal G1 (lead, ms):   {:.3f} {:.3f} {:.3f} {:.3f} {:.3f} {:.3f}\n", 1e3 * ff.g[1](0, 0),
             1e3 * ff.g[1](1, 1), 1e3 * ff.g[1](2, 2), 1e3 * ff.g[1](3, 3), 1e3 * ff.g[1](4, 4), 1e3 * ff.g[1](5, 5));
  for (double f : {1.0, 2.0, 5.0, 10.0})
    fmt::print("  max |H G - I| over 0-{:g} Hz: {:.3g}\n", f, design::max_inverse_error(m, ff, f));
  fmt::print("marths design: {}\n", o.out.string());
  return 0;
}

}  // namespace marths::launcher
