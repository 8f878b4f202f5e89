#include "services/marths/process.hpp"

#include "services/marths/hosts.hpp"

#include <fcntl.h>
#include <spawn.h>

#include <cstring>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>

extern char** environ;

namespace marths::launcher {

std::filesystem::path self_dir() { return std::filesystem::read_symlink("/proc/self/exe").parent_path(); }

Child spawn(const std::string& service, const std::vector<std::string>& args, const std::filesystem::path& log,
            const SpawnOptions& options) {
  const std::string program = options.program.empty() ? "marths-" + service : options.program;
  const std::filesystem::path exe = (options.bin_dir.empty() ? self_dir() : options.bin_dir) / program;
  // Only here can it be checked; on another host the prefix reports it.
  if (options.bin_dir.empty() && !std::filesystem::exists(exe)) {
    throw std::runtime_error(fmt::format("cannot find {} (expected beside marths)", exe.string()));
  }
  std::vector<std::string> argv_s = options.prefix;
  if (options.remote_shell) {
    argv_s.push_back("env");
    for (const auto& [k, v] : options.env) argv_s.push_back(shell_quote(k + "=" + v));
    argv_s.push_back(shell_quote(exe.string()));
    for (const std::string& a : args) argv_s.push_back(shell_quote(a));
  } else {
    argv_s.push_back(exe.string());
    argv_s.insert(argv_s.end(), args.begin(), args.end());
  }
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::vector<std::string> env_s;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string kv(*e);
    bool replaced = false;
    for (const auto& [k, v] : options.env) replaced = replaced || kv.rfind(k + "=", 0) == 0;
    if (!replaced) env_s.push_back(kv);
  }
  for (const auto& [k, v] : options.env) env_s.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  Child c;
  c.service = service;
  c.log = log.string();
  // posix_spawnp: a prefix such as `ip` is found on PATH.
  const int rc = posix_spawnp(&c.pid, argv_s.front().c_str(), &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error(fmt::format("cannot start {}: {}", argv_s.front(), std::strerror(rc)));
  c.running = true;
  return c;
}

std::string tail_of(const std::string& path, int lines) {
  std::ifstream in(path);
  std::vector<std::string> all;
  for (std::string l; std::getline(in, l);) all.push_back(l);
  std::string out;
  for (std::size_t i = all.size() > static_cast<std::size_t>(lines) ? all.size() - lines : 0; i < all.size(); ++i)
    out += "    " + all[i] + "\n";
  return out;
}

}  // namespace marths::launcher
