// The record file alone (no DDS): what a reader finds after a clean close,
// and after the writer died between flushes. The reader is h5py, independent
// of the HDF5 calls the writer makes.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "services/recorder/recorder_file.hpp"

namespace {

using marths::recorder::ColumnType;
using marths::recorder::RecordFile;

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / (name + "_" + std::to_string(getpid()) + ".mat");
}

// Runs a python snippet with `path` bound; returns its stdout (one line).
std::string h5py(const std::filesystem::path& path, const std::string& code) {
  const std::string cmd = "/usr/bin/python3 -c \"import h5py; f = h5py.File('" + path.string() + "', 'r'); " + code + "\" 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return "popen failed";
  std::string out;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) out += buf;
  pclose(p);
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

void write_rows(marths::recorder::Table& t, int step_col, int x_col, int name_col, std::uint64_t from, std::uint64_t to) {
  for (std::uint64_t k = from; k < to; ++k) {
    t.begin_row();
    t.put1<std::uint64_t>(step_col, k);
    double x[6] = {static_cast<double>(k), 1, 2, 3, 4, 5};
    t.put(x_col, x);
    t.put_text(name_col, "abc");
  }
}

TEST(RecordFile, ReadBackByH5py) {
  const auto path = temp("record_file");
  {
    RecordFile f(path, "unit");
    auto& t = f.table("Target");
    const int step = t.add_column("step", ColumnType::u64);
    const int x = t.add_column("x", ColumnType::f64, 6);
    const int name = t.add_column("name", ColumnType::text, 8);
    f.table("Empty").add_column("v", ColumnType::f64);
    write_rows(t, step, x, name, 0, 5000);
    f.flush();
    write_rows(t, step, x, name, 5000, 7000);
    f.write_counts("counts", {{"Target", 7000}});
    f.close();
  }
  EXPECT_EQ(h5py(path, "print(f['Target/x'].shape, int(f['Target/step'][-1]), f['Target/x'][6999, 0], "
                       "bytes(f['Target/name'][3]).rstrip(bytes(1)).decode(), f['Empty/v'].shape, "
                       "int(f['counts/Target'][0]), f['Target/x'].attrs['MATLAB_class'].decode())"),
            "(7000, 6) 6999 6999.0 abc (0,) 7000 double");
  std::filesystem::remove(path);
}

TEST(RecordFile, WriterKilledBetweenFlushesKeepsFlushedRows) {
  const auto path = temp("record_file_killed");
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    RecordFile f(path, "unit");
    auto& t = f.table("Target");
    const int step = t.add_column("step", ColumnType::u64);
    const int x = t.add_column("x", ColumnType::f64, 6);
    const int name = t.add_column("name", ColumnType::text, 8);
    write_rows(t, step, x, name, 0, 3000);
    f.flush();
    write_rows(t, step, x, name, 3000, 4000);  // buffered, never flushed
    _exit(0);                                   // as SIGKILL: no close, no destructors
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  EXPECT_EQ(h5py(path, "print(f['Target/step'].shape[0], int(f['Target/step'][-1]))"), "3000 2999");
  std::filesystem::remove(path);
}

}  // namespace
