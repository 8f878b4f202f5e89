#include "common/formats/resolved_test.hpp"

#include <fstream>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::formats {

void write_resolved_test(const std::filesystem::path& file, const TestDefinition& t) {
  std::ofstream f(file);
  f << "# " << t.file.string() << " as run, after --set; hash " << fmt::format("{:016x}", t.hash) << "\n"
    << t.canonical_yaml << "\n";
  if (!f) throw std::runtime_error(fmt::format("cannot write {}", file.string()));
}

}  // namespace marths::formats
