#pragma once
// Child processes of the launcher: a marths service started with its log
// file, optionally under a command prefix that places it on another host
// (`ip netns exec NS`, `ssh HOST`), with extra environment variables.
#include <sys/types.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace marths::launcher {

struct Child {
  std::string service;
  pid_t pid = -1;
  bool running = false;
  int exit_code = -1;
  std::string log;
};

struct SpawnOptions {
  std::vector<std::string> prefix;                         // run the service through this command
  std::vector<std::pair<std::string, std::string>> env;    // added to (or replacing in) this environment
  // The prefix hands one command line to a shell on the other side (ssh): the
  // environment then goes in as `env K=V`, every argument quoted.
  bool remote_shell = false;
  std::filesystem::path bin_dir;                           // the service's folder there; empty: self_dir()
  std::string program;                                     // instead of marths-SERVICE (e.g. "marths")
};

// The directory of the running `marths` executable; the services live beside it.
std::filesystem::path self_dir();

// Starts `marths-SERVICE ARGS...` with stdout and stderr to `log`, stdin from
// /dev/null. Throws naming the executable when it is missing or cannot start.
Child spawn(const std::string& service, const std::vector<std::string>& args, const std::filesystem::path& log,
            const SpawnOptions& options = {});

// The last `lines` lines of a log file, indented, for error reports.
std::string tail_of(const std::string& path, int lines);

}  // namespace marths::launcher
