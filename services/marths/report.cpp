#include "services/marths/report.hpp"

#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include <fmt/format.h>

extern char** environ;

namespace marths::launcher {

std::filesystem::path find_report_script() {
  const std::filesystem::path exe_dir = std::filesystem::read_symlink("/proc/self/exe").parent_path();
  std::vector<std::filesystem::path> candidates{exe_dir / "report.py", exe_dir / "../share/marths/report.py"};
#ifdef MARTHS_REPORT_SCRIPT
  candidates.emplace_back(MARTHS_REPORT_SCRIPT);
#endif
  for (const auto& c : candidates)
    if (std::filesystem::exists(c)) return std::filesystem::weakly_canonical(c);
  std::string tried;
  for (const auto& c : candidates) tried += " " + c.string();
  throw std::runtime_error(fmt::format("marths report: cannot find report.py (tried{})", tried));
}

int report(const ReportOptions& o) {
  if (!std::filesystem::is_directory(o.dir)) {
    throw std::runtime_error(fmt::format("marths report: {} is not a folder", o.dir.string()));
  }
  if (!std::filesystem::exists(o.python)) {
    throw std::runtime_error(fmt::format("marths report: {} not found (apt-get install python3)", o.python));
  }
  const std::filesystem::path script = find_report_script();
  std::vector<std::string> args{o.python, script.string(), o.dir.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, o.python.c_str(), nullptr, nullptr, argv.data(), environ);
  if (rc != 0) throw std::runtime_error(fmt::format("marths report: cannot start {}: {}", o.python, std::strerror(rc)));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error(fmt::format("marths report: waitpid: {}", std::strerror(errno)));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace marths::launcher
