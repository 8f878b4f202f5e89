#pragma once

#include <filesystem>
#include <string>

namespace marths::launcher {

struct ReportOptions {
  std::filesystem::path dir;       // a run's --out folder, with record.mat
  std::string python = "/usr/bin/python3";
};

// `marths report DIR`: runs scripts/report.py over the run's record, which
// writes the PNG plots and DIR/report.md. Returns the script's exit code.
int report(const ReportOptions& options);

// Where report.py is: beside the executable (an installed or copied tree),
// then ../share/marths, then the source tree this binary was built from.
std::filesystem::path find_report_script();

}  // namespace marths::launcher
