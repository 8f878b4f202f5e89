#include "common/ground_motion.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <string>

#include <unistd.h>

#ifndef MARTHS_DATA_DIR
#error "MARTHS_DATA_DIR must be defined (string literal naming the repository's data directory)"
#endif

namespace {

const std::filesystem::path kDir = std::filesystem::path(MARTHS_DATA_DIR) / "ground_motions";
constexpr double kG = marths::kStandardGravity;

double peak_abs(const marths::GroundMotion& gm) {
  double m = 0.0;
  for (double a : gm.accel) m = std::max(m, std::abs(a));
  return m;
}

// Plain gtest rather than gmock's HasSubstr so the test links with gtest alone.
template <typename F>
void expect_error(F&& f, std::initializer_list<const char*> needles) {
  try {
    f();
    ADD_FAILURE() << "expected GroundMotionError, nothing was thrown";
  } catch (const marths::GroundMotionError& e) {
    const std::string msg = e.what();
    for (const char* n : needles) {
      EXPECT_NE(msg.find(n), std::string::npos) << "message: \"" << msg << "\"\nlacks: \"" << n << "\"";
    }
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected GroundMotionError, got another exception: " << e.what();
  }
}

marths::GroundMotion at2(const std::string& text, double scale = 1.0) {
  std::istringstream in(text);
  return marths::parse_at2(in, "mem.AT2", scale);
}

marths::GroundMotion csv(const std::string& text, double scale = 1.0) {
  std::istringstream in(text);
  return marths::parse_csv(in, "mem.csv", scale);
}

const std::string kHeader =
    "PEER NGA STRONG MOTION DATABASE RECORD\n"
    "TEST EVENT\n"
    "ACCELERATION TIME SERIES IN UNITS OF G\n"
    "NPTS=   7, DT=   .0100 SEC,\n";

}  // namespace

// Expected values below are copied from the file text; the peaks were found
// independently with
//   awk 'NR>4{for(i=1;i<=NF;i++){n++;v=$i+0;a=v<0?-v:v;if(a>m){m=a;s=$i;k=n}}}
//        END{print n,s,k}' FILE
// (cross-checked with a Python one-liner): I-ELC180.AT2 -> 4000 -0.312881E+00
// at sample 216; RSN6...AT2 -> 5372 -.2807955E+00 at sample 219; the csv
// (awk -F, on column 2) -> 1560 rows, -0.31882 at t = 2.04 s.
TEST(GroundMotionFiles, OldPeerHeaderElCentro) {
  const auto gm = marths::load_ground_motion(kDir / "I-ELC180.AT2");
  ASSERT_EQ(gm.accel.size(), 4000u);
  EXPECT_DOUBLE_EQ(gm.dt, 0.01);
  EXPECT_DOUBLE_EQ(gm.accel.front(), -0.640318E-02 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[1], -0.602871E-02 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[5], 0.687650E-02 * kG);  // first value of data line 2
  EXPECT_DOUBLE_EQ(gm.accel[999], 0.194225E-01 * kG);
  EXPECT_DOUBLE_EQ(gm.accel.back(), 0.945934E-04 * kG);
  EXPECT_DOUBLE_EQ(peak_abs(gm), 0.312881 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[215], -0.312881 * kG);
  EXPECT_DOUBLE_EQ(gm.duration(), 39.99);
  EXPECT_NE(gm.source.find("I-ELC180.AT2"), std::string::npos);
}

TEST(GroundMotionFiles, NgaWest2HeaderElCentro) {
  const auto gm = marths::load_ground_motion(kDir / "RSN6_IMPVALL.I_I-ELC180-hor1.AT2");
  ASSERT_EQ(gm.accel.size(), 5372u);
  EXPECT_DOUBLE_EQ(gm.dt, 0.01);
  EXPECT_DOUBLE_EQ(gm.accel.front(), .9984852E-03 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[4], .1000757E-02 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[999], -.1390165E-02 * kG);
  EXPECT_DOUBLE_EQ(gm.accel.back(), -.1790158E-03 * kG);
  EXPECT_DOUBLE_EQ(peak_abs(gm), .2807955 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[218], -.2807955 * kG);
}

TEST(GroundMotionFiles, ScaleMultipliesEveryValue) {
  const auto one = marths::load_ground_motion(kDir / "I-ELC180.AT2");
  const auto two = marths::load_ground_motion(kDir / "I-ELC180.AT2", 2.5);
  ASSERT_EQ(one.accel.size(), two.accel.size());
  for (std::size_t i = 0; i < one.accel.size(); ++i) ASSERT_DOUBLE_EQ(two.accel[i], 2.5 * one.accel[i]) << i;
  EXPECT_DOUBLE_EQ(two.dt, one.dt);
}

TEST(GroundMotionFiles, ChopraCsv) {
  const auto gm = marths::load_ground_motion(kDir / "elcentro_chopra_0p02s.csv");
  ASSERT_EQ(gm.accel.size(), 1560u);
  EXPECT_NEAR(gm.dt, 0.02, 1e-12);
  EXPECT_DOUBLE_EQ(gm.accel[0], 0.0);
  EXPECT_DOUBLE_EQ(gm.accel[1], 0.0063 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[2], 0.00364 * kG);
  EXPECT_DOUBLE_EQ(gm.accel[102], -0.31882 * kG);
  EXPECT_DOUBLE_EQ(peak_abs(gm), 0.31882 * kG);
  EXPECT_DOUBLE_EQ(gm.accel.back(), 0.0);
  EXPECT_NEAR(gm.duration(), 31.18, 1e-9);
}

TEST(GroundMotionFiles, MissingFile) {
  expect_error([] { marths::load_ground_motion(kDir / "no_such_record.AT2"); },
               {"no_such_record.AT2", "cannot open"});
  expect_error([] { marths::load_ground_motion(kDir); }, {"cannot open"});
}

TEST(GroundMotionFiles, NonFiniteScaleRejected) {
  expect_error([] { marths::load_ground_motion(kDir / "I-ELC180.AT2", std::numeric_limits<double>::quiet_NaN()); },
               {"I-ELC180.AT2", "scale"});
  expect_error([] { at2(kHeader + "1 2 3 4 5\n6 7\n", std::numeric_limits<double>::infinity()); },
               {"mem.AT2", "scale"});
}

TEST(GroundMotionAt, InterpolatesAndIsZeroOutside) {
  marths::GroundMotion gm;
  gm.dt = 0.5;
  gm.accel = {0.0, 2.0, -2.0};
  EXPECT_DOUBLE_EQ(gm.at(0.0), 0.0);
  EXPECT_DOUBLE_EQ(gm.at(0.25), 1.0);
  EXPECT_DOUBLE_EQ(gm.at(0.5), 2.0);
  EXPECT_DOUBLE_EQ(gm.at(0.75), 0.0);
  EXPECT_DOUBLE_EQ(gm.at(1.0), -2.0);
  EXPECT_DOUBLE_EQ(gm.at(1.0 + 1e-9), 0.0);
  EXPECT_DOUBLE_EQ(gm.at(-1e-9), 0.0);
  EXPECT_DOUBLE_EQ(gm.at(std::numeric_limits<double>::quiet_NaN()), 0.0);
  EXPECT_DOUBLE_EQ(gm.at(std::numeric_limits<double>::infinity()), 0.0);
  static_assert(noexcept(gm.at(0.0)));
  EXPECT_DOUBLE_EQ(marths::GroundMotion{}.at(0.0), 0.0);
}

TEST(GroundMotionAt, MatchesSamplesOfRealRecord) {
  const auto gm = marths::load_ground_motion(kDir / "I-ELC180.AT2");
  EXPECT_DOUBLE_EQ(gm.at(2.15), gm.accel[215]);
  EXPECT_NEAR(gm.at(2.155), 0.5 * (gm.accel[215] + gm.accel[216]), 1e-9);
  EXPECT_DOUBLE_EQ(gm.at(gm.duration()), gm.accel.back());
}

TEST(GroundMotionParse, UnitsAndVariantsInMemory) {
  const auto g = at2(kHeader + "1 2 3 4 5\n6 +7\n");
  ASSERT_EQ(g.accel.size(), 7u);
  EXPECT_DOUBLE_EQ(g.accel[6], 7.0 * kG);

  const auto cm = at2("T\nE\nACCELERATION TIME HISTORY IN UNITS OF CM/S/S\n3    0.0050    NPTS, DT\n1 -.5E+00 200\n");
  ASSERT_EQ(cm.accel.size(), 3u);
  EXPECT_DOUBLE_EQ(cm.dt, 0.005);
  EXPECT_DOUBLE_EQ(cm.accel[1], -0.005);
  EXPECT_DOUBLE_EQ(cm.accel[2], 2.0);

  const auto m = csv("time,acc (m/s^2)\r\n0,1\r\n0.01,2\r\n0.02,3\r\n", 2.0);
  ASSERT_EQ(m.accel.size(), 3u);
  EXPECT_NEAR(m.dt, 0.01, 1e-15);
  EXPECT_DOUBLE_EQ(m.accel[2], 6.0);
}

TEST(GroundMotionErrors, TruncatedAt2) {
  expect_error([] { at2(kHeader + "1 2 3 4 5\n6\n"); }, {"mem.AT2:6:", "truncated", "expected 7 values, found 6"});
}

TEST(GroundMotionErrors, NonNumericToken) {
  expect_error([] { at2(kHeader + "1 2 3 4 5\n6 x7\n"); }, {"mem.AT2:6:", "non-numeric", "'x7'"});
  expect_error([] { at2(kHeader + "1 2 3,4 5\n6 7\n"); }, {"mem.AT2:5:", "'3,4'"});
}

TEST(GroundMotionErrors, MissingHeader) {
  expect_error([] { at2("  -0.640318E-02  -0.602871E-02   0.530416E-03\n"); }, {"mem.AT2:1:", "missing header"});
  expect_error([] { at2(""); }, {"mem.AT2", "missing header"});
  expect_error([] { at2("PEER\nTITLE\n"); }, {"mem.AT2:3:", "header too short", "found 2"});
}

TEST(GroundMotionErrors, BadNptsLine) {
  expect_error([] { at2("T\nE\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=  abc, DT= .01 SEC\n1\n"); },
               {"mem.AT2:4:", "NPTS", "'abc'"});
  expect_error([] { at2("T\nE\nACCELERATION TIME SERIES IN UNITS OF G\nnumber of points 3\n1 2 3\n"); },
               {"mem.AT2:4:", "cannot read NPTS/DT", "'number of points 3'"});
  expect_error([] { at2("T\nE\nacceleration time series in units of g\nnpts=  3, dt= .01q sec\n1 2 3\n"); },
               {"mem.AT2:4:", "DT", "'.01q'"});
  expect_error([] { at2("T\nE\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=  0, DT= .01 SEC\n"); },
               {"mem.AT2:4:", "NPTS must be positive"});
  expect_error([] { at2("T\nE\nACCELERATION TIME SERIES IN UNITS OF G\n3    0.0000    NPTS, DT\n1 2 3\n"); },
               {"mem.AT2:4:", "DT must be positive", "'0.0000'"});
  expect_error([] { at2("T\nE\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS= 3, DT= -0.01 SEC\n1 2 3\n"); },
               {"mem.AT2:4:", "DT must be positive", "'-0.01'"});
}

TEST(GroundMotionErrors, NonFiniteValue) {
  expect_error([] { at2(kHeader + "1 2 nan 4 5\n6 7\n"); }, {"mem.AT2:5:", "non-finite", "'nan'"});
  expect_error([] { at2(kHeader + "1 2 3 4 5\n-inf 7\n"); }, {"mem.AT2:6:", "non-finite", "'-inf'"});
  expect_error([] { at2(kHeader + "1 2 3 4 5\n6 1e999\n"); }, {"mem.AT2:6:", "'1e999'"});
  expect_error([] { csv("time,acc (g)\n0,0\n0.02,NaN\n"); }, {"mem.csv:3:", "non-finite", "'NaN'"});
}

TEST(GroundMotionErrors, ExtraValues) {
  expect_error([] { at2(kHeader + "1 2 3 4 5\n6 7 8\n"); }, {"mem.AT2:6:", "extra value '8'", "NPTS=7"});
  expect_error([] { at2(kHeader + "1 2 3 4 5\n6 7\n\n9\n"); }, {"mem.AT2:8:", "extra value '9'"});
}

TEST(GroundMotionErrors, BadUnits) {
  expect_error([] { at2("T\nE\nVELOCITY TIME SERIES IN UNITS OF CM/S\nNPTS= 1, DT= .01 SEC\n1\n"); },
               {"mem.AT2:3:", "unknown units", "'CM/S'"});
  expect_error([] { at2("T\nE\nACCELERATION TIME SERIES\nNPTS= 1, DT= .01 SEC\n1\n"); },
               {"mem.AT2:3:", "unknown units"});
  expect_error([] { csv("time,acc (furlongs)\n0,0\n0.02,1\n"); }, {"mem.csv:1:", "unknown units", "'furlongs'"});
  expect_error([] { csv("time,acc\n0,0\n0.02,1\n"); }, {"mem.csv:1:", "unknown units"});
  expect_error([] { at2("T\nE\nAcceleration in units of Furlongs/s/s\nNPTS= 1, DT= .01 SEC\n1\n"); },
               {"mem.AT2:3:", "'Furlongs/s/s'"});
}

TEST(GroundMotionErrors, CsvNonUniformStep) {
  expect_error([] { csv("time,acc (g)\n0,0\n0.02,1\n0.04,2\n0.08,3\n0.10,4\n"); },
               {"mem.csv:5:", "non-uniform time step", "'0.08,3'"});
  expect_error([] { csv("time,acc (g)\n0,0\n0,1\n"); }, {"mem.csv:3:", "time does not increase"});
}

TEST(GroundMotionErrors, CsvColumnCount) {
  expect_error([] { csv("time,acc (g)\n0,0\n0.02,1,5\n"); }, {"mem.csv:3:", "expected 2 columns", "found 3"});
  expect_error([] { csv("time,acc (g)\n0,0\n0.02\n"); }, {"mem.csv:3:", "found 1"});
  expect_error([] { csv("time,acc (g)\n0,0\n0.02,abc\n"); }, {"mem.csv:3:", "non-numeric", "'abc'"});
  expect_error([] { csv("0,0\n0.02,1\n"); }, {"mem.csv:1:", "missing header"});
  expect_error([] { csv("time,acc (g)\n0,0\n"); }, {"mem.csv", "at least 2"});
}

TEST(GroundMotionFormat, DetectedByContentNotExtension) {
  // Per-process directory so parallel ctest runs do not collide.
  const auto tmp = std::filesystem::temp_directory_path() / ("marths_gm_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(tmp);
  const auto opts = std::filesystem::copy_options::overwrite_existing;
  std::filesystem::copy_file(kDir / "I-ELC180.AT2", tmp / "record.txt", opts);
  std::filesystem::copy_file(kDir / "elcentro_chopra_0p02s.csv", tmp / "record.AT2", opts);
  std::ofstream(tmp / "junk.AT2") << "hello world\nnot a record\n";
  std::ofstream(tmp / "empty.csv") << "";
  EXPECT_EQ(marths::load_ground_motion(tmp / "record.txt").accel.size(), 4000u);
  EXPECT_EQ(marths::load_ground_motion(tmp / "record.AT2").accel.size(), 1560u);
  expect_error([&] { marths::load_ground_motion(tmp / "junk.AT2"); },
               {"junk.AT2:1:", "unrecognized format", "'hello world'"});
  expect_error([&] { marths::load_ground_motion(tmp / "empty.csv"); }, {"empty.csv", "empty"});
  std::filesystem::remove_all(tmp);
}
