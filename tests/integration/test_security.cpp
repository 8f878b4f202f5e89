// DDS Security end to end, with real Cyclone participants on loopback
// (domains 93..99): the paper example with every service certified, and
// intruders without certificates or without permission, watched by a
// certified observer of the plant's DaqSample.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <iostream>
#include <regex>
#include <sstream>

namespace {

namespace fs = std::filesystem;
const std::string kBin = MARTHS_BIN_DIR;
const std::string kSource = MARTHS_SOURCE_DIR;
const std::string kIntruder = MARTHS_INTRUDER;
const std::string kExample = kSource + "/deploy/examples/paper-sdof.yaml";

struct Result {
  int exit_code = -1;
  std::string output;
};

Result sh(const std::string& cmd) {
  Result r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (fgets(buf, sizeof buf, p)) r.output += buf;
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double number(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(pattern))) return std::nan("");
  return std::stod(m[1]);
}

std::string guid_of(const std::string& intruder_output) {
  std::smatch m;
  if (!std::regex_search(intruder_output, m, std::regex("participant ([0-9a-f:]{35}) on domain"))) return "?";
  return m[1];
}

fs::path fresh_dir(const std::string& name) {
  const auto d = fs::temp_directory_path() / (name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

// The plant at rest: the LVDTs' noise is 0.005 mm (std), so 0.1 mm is 20 sigma;
// the intruder commands 10 mm.
constexpr double kRestBound = 1e-4;
constexpr double kIntruderStroke = 0.01;

class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fresh_dir("marths_security_certs");
    if (sh("command -v openssl").exit_code != 0) {
      skip_ = "openssl is not installed (Debian package openssl)";
      return;
    }
    const Result r = sh(kSource + "/scripts/make_security.sh " + dir_.string());
    if (r.exit_code != 0) {
      skip_ = "scripts/make_security.sh failed:\n" + r.output;
      return;
    }
    // A certified participant that does nothing: fails only when the plugins
    // do not load (exit 1), ends after 0.2 s without samples otherwise (4).
    const Result p = sh(kIntruder + " observe --test " + kExample + " --set test.domain_id=99 --security " +
                        dir_.string() + " --identity recorder --duration 0.2");
    if (p.exit_code != 4 && p.output.find("dds_create_participant failed") != std::string::npos)
      skip_ = "Cyclone's DDS Security plugins are not available here:\n" + p.output;
    else if (p.exit_code != 4)
      broken_ = "a certified participant that does nothing failed:\n" + p.output;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  void SetUp() override {
    if (!skip_.empty()) GTEST_SKIP() << skip_;
    ASSERT_TRUE(broken_.empty()) << broken_;
  }

  static std::string run_cmd(const fs::path& out, int domain, bool secure, const std::string& extra) {
    return kBin + "/marths run " + kExample + " --out " + out.string() + " --no-progress --set test.domain_id=" +
           std::to_string(domain) + (secure ? " --security " + dir_.string() : "") + " " + extra;
  }
  static std::string intruder(const std::string& role, int domain, const std::string& identity,
                              const std::string& extra) {
    return kIntruder + " " + role + " --test " + kExample + " --set test.domain_id=" + std::to_string(domain) +
           (identity.empty() ? "" : " --security " + dir_.string() + " --identity " + identity) + " " + extra;
  }

  static fs::path dir_;
  static std::string skip_, broken_;
};
fs::path Security::dir_;
std::string Security::skip_, Security::broken_;

// A run at rest (no ground motion: every legitimate command is 0), 3 s of
// test, while an intruder writes beside it and an observer watches DaqSample.
// Lockstep: the plant steps on every command it takes, so any intruder's
// command that got through would show, and the machine's load does not.
const std::string kAtRest = "--mode lockstep --set test.duration=3 --set ground_motion.scale=0";

TEST_F(Security, PaperExampleSameRmsWithAndWithoutSecurity) {
  // Lockstep is deterministic: security must change nothing in the result.
  const auto out = fresh_dir("marths_sec_paper");
  const Result plain = sh(run_cmd(out / "plain", 94, false, "--mode lockstep --set test.duration=4"));
  ASSERT_EQ(plain.exit_code, 0) << plain.output;
  const Result secure = sh(run_cmd(out / "secure", 93, true, "--mode lockstep --set test.duration=4"));
  ASSERT_EQ(secure.exit_code, 0) << secure.output;
  const std::string s0 = read_file(out / "plain" / "summary.json");
  const std::string s1 = read_file(out / "secure" / "summary.json");
  const double planned = number(s1, "\"steps_planned\": ([0-9]+)");
  EXPECT_EQ(planned, 4 * 1024 + 1);
  EXPECT_EQ(number(s1, "\"steps_completed\": ([0-9]+)"), planned);
  const double rms0 = number(s0, "\"rms_error_pct\": ([0-9.eE+-]+)");
  const double rms1 = number(s1, "\"rms_error_pct\": ([0-9.eE+-]+)");
  EXPECT_GT(rms1, 1.0);  // the example tracks with some error; not a degenerate run
  EXPECT_EQ(rms1, rms0) << "summary.json prints 6 significant digits";
  fs::remove_all(out);
}

TEST_F(Security, IntruderWithoutCertificatesCannotMoveThePlant) {
  const auto out = fresh_dir("marths_sec_nocert");
  auto run = std::async(std::launch::async, [&] { return sh(run_cmd(out, 95, true, kAtRest)); });
  auto observer = std::async(std::launch::async, [&] { return sh(intruder("observe", 95, "recorder", "--duration 40")); });
  const Result attack = sh(intruder("write", 95, "", "--duration 10 --stroke " + std::to_string(kIntruderStroke)));
  const Result r = run.get();
  const Result seen = observer.get();
  std::cout << attack.output << seen.output;
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // Nobody in the secured test matched the intruder's writer.
  EXPECT_EQ(attack.exit_code, 0) << attack.output;
  EXPECT_GT(number(attack.output, "wrote ([0-9]+) ActuatorCommand"), 1000) << attack.output;
  EXPECT_EQ(number(attack.output, "readers matched at most ([0-9]+)"), 0) << attack.output;
  // The plant stayed at rest the whole test.
  ASSERT_EQ(seen.exit_code, 0) << seen.output;
  EXPECT_GT(number(seen.output, "observer: ([0-9]+) DaqSample"), 1000) << seen.output;
  EXPECT_LT(number(seen.output, "max \\|stroke\\| ([0-9.eE+-]+) m"), kRestBound) << seen.output;
  // The attempt is visible: the plant's Event names the intruder's participant
  // and process, in the run's summary and in the plant's log.
  const std::string summary = read_file(out / "summary.json");
  const std::string guid = guid_of(attack.output);
  EXPECT_NE(summary.find("\"code\": \"intruder\""), std::string::npos) << summary;
  const std::string log = read_file(out / "plant.log");
  EXPECT_NE(log.find("intruder: participant " + guid + " (process marths-intruder"), std::string::npos)
      << attack.output << log;
  fs::remove_all(out);
}

TEST_F(Security, WithoutSecurityTheSameIntruderMovesThePlant) {
  // The control experiment: the intruder above is a real threat.
  const auto out = fresh_dir("marths_sec_open");
  auto run = std::async(std::launch::async, [&] { return sh(run_cmd(out, 96, false, kAtRest)); });
  auto observer = std::async(std::launch::async, [&] { return sh(intruder("observe", 96, "", "--duration 40")); });
  const Result attack = sh(intruder("write", 96, "", "--duration 10 --stroke " + std::to_string(kIntruderStroke)));
  const Result r = run.get();
  const Result seen = observer.get();
  std::cout << attack.output << seen.output;
  EXPECT_EQ(attack.exit_code, 0) << attack.output;
  EXPECT_GE(number(attack.output, "readers matched at most ([0-9]+)"), 1) << attack.output;
  ASSERT_EQ(seen.exit_code, 0) << seen.output;
  EXPECT_GT(number(seen.output, "max \\|stroke\\| ([0-9.eE+-]+) m"), 1e-3) << seen.output << r.output;
  // Without security the plant can only tell that a second participant writes
  // its commands; it says so, naming it.
  const std::string log = read_file(out / "plant.log");
  EXPECT_NE(log.find("2 participants write marths_ActuatorCommand (one expected)"), std::string::npos) << log;
  EXPECT_NE(log.find(guid_of(attack.output)), std::string::npos) << attack.output << log;
  EXPECT_NE(read_file(out / "summary.json").find("\"code\": \"intruder\""), std::string::npos);
  fs::remove_all(out);
}

TEST_F(Security, CertifiedIntruderWithoutPermissionIsRefused) {
  // Valid certificates of the test's CA, but no grant to write
  // ActuatorCommand: numsub's (it writes Target) and the recorder's (it reads
  // everything). Cyclone refuses the writer itself.
  const auto out = fresh_dir("marths_sec_noperm");
  // Long enough for both intruders to join while it runs (the plant must be
  // there to log them); at rest, so nothing asserted depends on it.
  const std::string at_rest_8s = "--mode lockstep --set test.duration=8 --set ground_motion.scale=0";
  auto run = std::async(std::launch::async, [&] { return sh(run_cmd(out, 97, true, at_rest_8s)); });
  auto observer = std::async(std::launch::async, [&] { return sh(intruder("observe", 97, "recorder", "--duration 40")); });
  // While the test runs: numsub has answered step 500 (its progress, read
  // with the certified monitor), however fast or loaded the machine is.
  const Result running =
      sh("timeout 60 sh -c 'until [ -f " + (out / "test.yaml").string() + " ]; do sleep 0.05; done; " + kBin +
         "/marths monitor --test " + (out / "test.yaml").string() + " --security " + dir_.string() +
         " --json --rate 20 --duration 60 | grep -m1 -E \"\\\"numsub\\\": [{][^}]*\\\"progress\\\": "
         "([5-9][0-9]{2}|[1-9][0-9]{3,})\" >/dev/null'");
  ASSERT_EQ(running.exit_code, 0) << "numsub never reached step 500: " << running.output;
  auto as_numsub = std::async(std::launch::async, [&] { return sh(intruder("write", 97, "numsub", "--duration 2")); });
  auto as_recorder =
      std::async(std::launch::async, [&] { return sh(intruder("write", 97, "recorder", "--duration 2")); });
  const std::pair<const char*, Result> attacks[] = {{"numsub", as_numsub.get()}, {"recorder", as_recorder.get()}};
  std::vector<std::string> guids;
  for (const auto& [who, attack] : attacks) {
    std::cout << who << ": " << attack.output;
    guids.push_back(guid_of(attack.output));
    EXPECT_EQ(attack.exit_code, 3) << who << ": " << attack.output;
    EXPECT_NE(attack.output.find("dds_create_writer(marths_ActuatorCommand) refused: Not Allowed By Security"),
              std::string::npos)
        << who << ": " << attack.output;
  }
  const Result r = run.get();
  const Result seen = observer.get();
  std::cout << seen.output;
  EXPECT_EQ(r.exit_code, 0) << r.output;
  ASSERT_EQ(seen.exit_code, 0) << seen.output;
  EXPECT_LT(number(seen.output, "max \\|stroke\\| ([0-9.eE+-]+) m"), kRestBound) << seen.output;
  // Refused before anything reached the wire: the plant only logs that a
  // certified participant came and went.
  const std::string log = read_file(out / "plant.log");
  for (const std::string& g : guids) {
    EXPECT_NE(log.find("participant " + g + " joined domain 97 (authenticated)"), std::string::npos) << g << "\n" << log;
  }
  EXPECT_EQ(read_file(out / "summary.json").find("\"code\": \"intruder\""), std::string::npos);
  fs::remove_all(out);
}

TEST_F(Security, PermissionsSignedByAnotherCaAreRefused) {
  // numsub's certificate with a permissions document that grants
  // ActuatorCommand, signed by a CA of the intruder's own: no participant.
  const fs::path forged = fresh_dir("marths_sec_forged");
  fs::create_directories(forged);
  for (const char* f : {"identity_ca.pem", "permissions_ca.pem", "governance.p7s"})
    fs::copy_file(dir_ / f, forged / f);
  fs::create_directories(forged / "numsub");
  for (const char* f : {"identity.pem", "identity_key.pem"}) fs::copy_file(dir_ / "numsub" / f, forged / "numsub" / f);
  std::string xml = read_file(dir_ / "numsub" / "permissions.xml");
  xml = std::regex_replace(xml, std::regex("<topic>marths_Target</topic>"),
                           "<topic>marths_Target</topic><topic>marths_ActuatorCommand</topic>", std::regex_constants::format_first_only);
  std::ofstream(forged / "numsub" / "permissions.xml") << xml;
  const std::string f = forged.string();
  const Result ca = sh("openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -subj /CN=intruder -days 2"
                       " -keyout " + f + "/k.pem -out " + f + "/ca.pem && openssl smime -sign -text -in " + f +
                       "/numsub/permissions.xml -out " + f + "/numsub/permissions.p7s -signer " + f +
                       "/ca.pem -inkey " + f + "/k.pem");
  ASSERT_EQ(ca.exit_code, 0) << ca.output;
  const Result attack = sh(kIntruder + " write --test " + kExample + " --set test.domain_id=98 --security " + f +
                           " --identity numsub --duration 1");
  EXPECT_EQ(attack.exit_code, 1) << attack.output;
  EXPECT_NE(attack.output.find("dds_create_participant failed"), std::string::npos) << attack.output;
  EXPECT_EQ(attack.output.find("wrote"), std::string::npos) << attack.output;
  fs::remove_all(forged);
}

TEST_F(Security, MissingCertificateIsNamedBeforeAnythingStarts) {
  const auto out = fresh_dir("marths_sec_missing");
  const fs::path partial = out / "certs";
  fs::create_directories(partial);
  for (const char* f : {"identity_ca.pem", "permissions_ca.pem", "governance.p7s"}) fs::copy_file(dir_ / f, partial / f);
  fs::copy(dir_ / "launcher", partial / "launcher");
  fs::copy(dir_ / "plant", partial / "plant");
  // No controller folder: the launcher says so and starts nothing.
  const Result r = sh(kBin + "/marths run " + kExample + " --out " + (out / "run").string() +
                      " --no-progress --set test.domain_id=99 --security " + partial.string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find((partial / "controller" / "identity.pem").string()), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("marths-plant"), std::string::npos) << "no service should have started:\n" << r.output;
  // A service alone names its own missing file.
  const Result p = sh(kBin + "/marths-plant --test " + kExample + " --set test.domain_id=99 --security " +
                      (out / "nowhere").string());
  EXPECT_NE(p.exit_code, 0);
  EXPECT_NE(p.output.find("nowhere: not a directory"), std::string::npos) << p.output;
  // And the script names what it does not know.
  const Result s = sh(kSource + "/scripts/make_security.sh " + (out / "x").string() + " --services plant,intruder");
  EXPECT_NE(s.exit_code, 0);
  EXPECT_NE(s.output.find("'intruder' has no line in"), std::string::npos) << s.output;
  fs::remove_all(out);
}

}  // namespace
