// The reference instrument's log as marths-instrument and marths calibrate
// read it: units at the edge, SI inside, and every bad row refused with its
// file, line and column.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/config.hpp"
#include "services/instrument/instrument_log.hpp"

namespace marths::instrument {
namespace {

constexpr const char* kHeader = "time [s], x [mm], y [mm], z [mm], rx [deg], ry [deg], rz [deg]\n";

std::string error_of(const std::string& text) {
  try {
    (void)parse_log(text, "k600.csv");
  } catch (const LogError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(InstrumentLog, ReadsUnitsIntoSi) {
  const InstrumentLog log = parse_log(std::string("# K600 export\n") + kHeader +
                                          "0.5, 1.5, -2, 0.25, 1, -0.5, 0\n"
                                          "0.51, +3e-1, 0, 0, 0, 0, 90\n",
                                      "k600.csv");
  ASSERT_EQ(log.time.size(), 2u);
  EXPECT_DOUBLE_EQ(log.time[0], 0.5);
  EXPECT_DOUBLE_EQ(log.pose[0][0], 1.5e-3);
  EXPECT_DOUBLE_EQ(log.pose[0][1], -2e-3);
  EXPECT_DOUBLE_EQ(log.pose[0][2], 0.25e-3);
  EXPECT_DOUBLE_EQ(log.pose[0][3], M_PI / 180.0);
  EXPECT_DOUBLE_EQ(log.pose[0][4], -0.5 * M_PI / 180.0);
  EXPECT_DOUBLE_EQ(log.pose[1][0], 0.3e-3);
  EXPECT_DOUBLE_EQ(log.pose[1][5], M_PI / 2.0);
  EXPECT_NE(log.units.find("x [mm]"), std::string::npos);
}

TEST(InstrumentLog, WithoutUnitsIsSi) {
  const InstrumentLog log = parse_log("time,x,y,z,rx,ry,rz\n1, 0.001, 0, 0, 0.01, 0, 0\n", "k600.csv");
  ASSERT_EQ(log.time.size(), 1u);
  EXPECT_DOUBLE_EQ(log.pose[0][0], 0.001);
  EXPECT_DOUBLE_EQ(log.pose[0][3], 0.01);
  const InstrumentLog ms = parse_log("time [ms],x [in],y,z,rx [mrad],ry,rz\n1500, 1, 0, 0, 2, 0, 0\n", "k600.csv");
  EXPECT_DOUBLE_EQ(ms.time[0], 1.5);
  EXPECT_DOUBLE_EQ(ms.pose[0][0], 0.0254);
  EXPECT_DOUBLE_EQ(ms.pose[0][3], 2e-3);
}

TEST(InstrumentLog, RefusesABadHeaderNamingTheColumn) {
  EXPECT_NE(error_of("time, x, y, z, rx, ry\n").find("k600.csv:1: the header has 6 columns"), std::string::npos);
  EXPECT_NE(error_of("time, x, y, z, rx, ry, yaw\n").find("k600.csv:1: column 7 (rz): is named 'yaw'"),
            std::string::npos);
  EXPECT_NE(error_of("time [s], x [furlong], y, z, rx, ry, rz\n").find("column 2 (x): unit 'furlong' is not one of m, mm"),
            std::string::npos);
  EXPECT_NE(error_of("time [s], x, y, z, rx [mm], ry, rz\n").find("column 5 (rx): unit 'mm' is not one of rad"),
            std::string::npos);
  EXPECT_NE(error_of("time [s, x, y, z, rx, ry, rz\n").find("column 1 (time): 'time [s': a unit is written in brackets"),
            std::string::npos);
  EXPECT_NE(error_of("").find("no header"), std::string::npos);
  EXPECT_NE(error_of(kHeader).find("no rows after the header"), std::string::npos);
}

TEST(InstrumentLog, RefusesEveryBadRowNamingLineAndColumn) {
  const std::string e = error_of(std::string(kHeader) +
                                 "0.0, 0, 0, 0, 0, 0, 0\n"
                                 "0.1, 0, abc, 0, 0, 0, 0\n"    // line 3
                                 "0.2, 0, 0, 0, inf, 0, 0\n"    // line 4
                                 "0.3, 0, 0, 0, 0, 0\n"         // line 5: six columns
                                 "0.3, 0, 0, 0, 0, 0, 0, 9\n"   // line 6: eight
                                 "0.25, 0, 0, 0, 0, 0, 0\n"     // line 7: goes back in time (0.2 was refused; 0.0 stands)
                                 "0.0, 0, 0, 0, 0, 0, 0\n"      // line 8: does not increase
                                 ", 0, 0, 0, 0, 0, 0\n"         // line 9: empty cell
                                 "0.4, 0, 0, 0, 0, 0, 1e999\n"  // line 10: out of range
  );
  EXPECT_NE(e.find("k600.csv:3: column 3 (y): 'abc' is not a number"), std::string::npos) << e;
  EXPECT_NE(e.find("k600.csv:4: column 5 (rx): 'inf' is not finite"), std::string::npos) << e;
  EXPECT_NE(e.find("k600.csv:5: 6 columns, expected 7"), std::string::npos) << e;
  EXPECT_NE(e.find("k600.csv:6: 8 columns, expected 7"), std::string::npos) << e;
  EXPECT_NE(e.find("k600.csv:8: column 1 (time): time 0 s does not increase"), std::string::npos) << e;
  EXPECT_NE(e.find("k600.csv:9: column 1 (time): '' is not a number"), std::string::npos) << e;
  EXPECT_NE(e.find("k600.csv:10: column 7 (rz): '1e999' is not a number"), std::string::npos) << e;
}

TEST(InstrumentLog, ManyBadRowsAreCappedAndBinaryIsRefused) {
  std::string text = kHeader;
  for (int i = 0; i < 100; ++i) text += "x, 0, 0, 0, 0, 0, 0\n";
  const std::string e = error_of(text);
  EXPECT_NE(e.find("100 problem(s)"), std::string::npos) << e;
  EXPECT_NE(e.find("... (more)"), std::string::npos) << e;
  std::string bin = kHeader;
  bin += std::string("\0\x01\xff,\x7f", 5) + ",0,0,0,0,0\n";
  EXPECT_NE(error_of(bin).find("k600.csv:2: column 1 (time)"), std::string::npos);
}

TEST(InstrumentLog, AMissingFileIsNamed) {
  try {
    (void)read_log("/nonexistent/k600.csv");
    FAIL();
  } catch (const LogError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/k600.csv: cannot read it"), std::string::npos);
  }
  const auto f = std::filesystem::temp_directory_path() / "marths_instrument_log_test.csv";
  {
    std::ofstream out(f);
    out << kHeader << "0, 1, 0, 0, 0, 0, 0\n0.01, 1, 0, 0, 0, 0, x\n";
  }
  try {
    (void)read_log(f);
    FAIL();
  } catch (const LogError& e) {
    EXPECT_NE(std::string(e.what()).find(f.string() + ":3: column 7 (rz)"), std::string::npos) << e.what();
  }
  std::filesystem::remove(f);
}

TEST(InstrumentLog, WhatAWriterWritesReadsBack) {
  // marths-rig's emulated instrument writes its log with these.
  const Vec6 pose{0.0123456789, -0.004, 2.5e-7, 0.1, -0.02, 3e-6};
  const InstrumentLog log = parse_log(log_header() + log_row(1000.0001220703125, pose) + log_row(1000.01, Vec6{}),
                                      "rig.csv");
  ASSERT_EQ(log.time.size(), 2u);
  EXPECT_NEAR(log.time[0], 1000.0001220703125, 1e-9);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(log.pose[0][i], pose[i], 1e-9) << i;       // 1 nm: finer than 0.02 mm
  for (int i = 3; i < 6; ++i) EXPECT_NEAR(log.pose[0][i], pose[i], 1e-9) << i;       // 1e-7 deg
  EXPECT_EQ(log.units, "time [s], x [mm], y [mm], z [mm], rx [deg], ry [deg], rz [deg]");
}

TEST(InstrumentLog, TheTimeOffsetIsANumberOrAuto) {
  const std::string example = std::string(MARTHS_SOURCE_DIR) + "/deploy/examples/paper-sdof.yaml";
  const TestDefinition absent = load_test(example);
  EXPECT_EQ(absent.instrument.time_offset_s, 0.0);  // the test's start
  const TestDefinition given = load_test(example, {"instrument.time_offset=-12.5 s"});
  EXPECT_EQ(given.instrument.time_offset_s, -12.5);
  const TestDefinition automatic = load_test(example, {"instrument.time_offset=auto"});
  EXPECT_TRUE(std::isnan(automatic.instrument.time_offset_s));  // estimated offline
  EXPECT_NE(automatic.hash, absent.hash);
  try {
    (void)load_test(example, {"instrument.time_offset=soon"});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("instrument.time_offset"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace marths::instrument
