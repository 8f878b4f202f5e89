// What every fuzz target shares: the input as a real file (the parsers read
// files, as marths does), the fixture files a test definition refers to, and
// the checks of what "handled" means.
//
// Handled: the parser either returns values that pass the target's checks
// (finite, inside the documented bounds) or throws the project's error type
// with a message that names the file. Anything else stops the run: another
// exception type escapes (libFuzzer reports the uncaught exception), a failed
// check calls fail() (abort), and the sanitizers, -timeout and -rss_limit_mb
// catch memory errors, undefined behaviour, hangs and unbounded allocation.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include <unistd.h>

namespace marths::fuzz {

[[noreturn]] inline void fail(const std::string& what) {
  std::fprintf(stderr, "\n==marths-fuzz== not handled: %s\n", what.c_str());
  std::abort();
}

inline void require(bool ok, const std::string& what) {
  if (!ok) fail(what);
}

inline void require_finite(double v, const std::string& what) {
  if (!std::isfinite(v)) fail(what + " is not finite");
}

// A folder of this process under the system's temporary folder, removed at
// exit; the fixtures (record, pins, matrices) are copied into it once.
inline const std::filesystem::path& work_dir() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path p =
        std::filesystem::temp_directory_path() / ("marths-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(p);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(work_dir(), ec);
    });
    return p;
  }();
  return dir;
}

// Writes the input to work_dir()/name and returns the path.
inline std::filesystem::path write_input(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path p = work_dir() / name;
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) fail("cannot write " + p.string());
  return p;
}

// Copies the project's data file (data/...) into work_dir() under `name`.
inline void fixture(const std::string& data_file, const std::string& name) {
  const std::filesystem::path to = work_dir() / name;
  if (std::filesystem::exists(to)) return;
  std::filesystem::copy_file(std::filesystem::path(MARTHS_DATA_DIR) / data_file, to);
}

// An error is handled when it names the file it is about.
inline void require_names(const std::exception& e, const std::filesystem::path& file) {
  const std::string_view msg = e.what();
  if (msg.find(file.filename().string()) == std::string_view::npos) {
    fail("the error does not name " + file.filename().string() + ": " + std::string(msg));
  }
}

// The input split at '\n' (the --set target: one assignment per line).
template <class F>
void for_each_line(const std::uint8_t* data, std::size_t size, F&& f) {
  const std::string_view s(reinterpret_cast<const char*>(data), size);
  std::size_t p = 0;
  while (p <= s.size()) {
    const std::size_t e = s.find('\n', p);
    f(s.substr(p, e == std::string_view::npos ? std::string_view::npos : e - p));
    if (e == std::string_view::npos) break;
    p = e + 1;
  }
}

}  // namespace marths::fuzz
