// The corpus of bad inputs in tests/bad_inputs (expected.tsv): every dump and config there
// must end in a poredry::Error that names the file and says what is wrong, never a crash.
// This test is built with AddressSanitizer and UndefinedBehaviorSanitizer around the dump
// reader and the config parser (tests/cpp/CMakeLists.txt), so an out-of-bounds read or an
// overflow on the way to the error fails it as well. The good fixtures are read too, so the
// readers' normal paths run under the sanitizers.
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "poredry/config.hpp"
#include "poredry/error.hpp"
#include "poredry/io.hpp"
#include "poredry/particles.hpp"

using namespace poredry;

namespace {
struct Case {
  std::string path, fragment;
};

std::vector<Case> corpus() {
  const std::string dir = POREDRY_BAD_INPUTS;
  std::ifstream in(dir + "/expected.tsv");
  std::vector<Case> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    auto tab = line.find('\t');
    out.push_back({dir + "/" + line.substr(0, tab), line.substr(tab + 1)});
  }
  return out;
}
}  // namespace

TEST(BadInputs, EveryFileIsRefusedWithItsMessage) {
  auto cases = corpus();
  ASSERT_GE(cases.size(), 30u);
  for (const auto& c : cases) {
    const bool is_dump = c.path.find("/dumps/") != std::string::npos;
    try {
      if (is_dump)
        read_dump(c.path);
      else
        load_config(c.path);
      ADD_FAILURE() << c.path << ": accepted";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(c.path, 0), 0u) << "the message does not start with the file: " << msg;
      EXPECT_NE(msg.find(c.fragment), std::string::npos) << msg;
    }
  }
}

TEST(BadInputs, GoodFilesStillRead) {
  for (const char* f : {"poly500.dump", "mono500.dump"}) {
    ParticleSet ps = read_dump(std::string(POREDRY_TEST_FIXTURES) + "/" + f);
    EXPECT_EQ(ps.size(), 500u);
  }
  RunConfig c = parse_config(default_config_toml(), "defaults");
  EXPECT_EQ(c.drying.temperature_K, 293.15);
}

// The bad-network corpus of tests/bad_inputs/make_bad_networks.py, written by
// tests/python/test_bad_networks.py into the folder named by POREDRY_BAD_NETWORKS: "read"
// cases end in an Error naming the file, every other case reads.
namespace {
// Reads every file of dir/expected.tsv (name, stage, fragment) with `read`: stage "read" must
// end in an Error starting with the path and holding the fragment, any other stage must read.
template <class Read>
int read_corpus(const std::string& dir, Read read) {
  std::ifstream in(dir + "/expected.tsv");
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string name, stage, fragment;
    std::getline(ss, name, '\t');
    std::getline(ss, stage, '\t');
    std::getline(ss, fragment);
    const std::string path = std::string(dir) + "/" + name;
    ++n;
    try {
      read(path);
      EXPECT_NE(stage, "read") << path << ": accepted";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(stage, "read") << path << ": " << msg;
      EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
      EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    }
  }
  return n;
}
}  // namespace

TEST(BadNetworks, EveryFileIsRefusedOrReads) {
  const char* dir = std::getenv("POREDRY_BAD_NETWORKS");
  if (!dir) GTEST_SKIP() << "POREDRY_BAD_NETWORKS not set (tests/python/test_bad_networks.py sets it)";
  EXPECT_GE(read_corpus(dir, [](const std::string& p) { io::read_network_h5(p); }), 30);
}

// The damaged checkpoints of tests/python/test_hardening.py (POREDRY_BAD_CHECKPOINTS).
TEST(BadCheckpoints, EveryFileIsRefusedOrReads) {
  const char* dir = std::getenv("POREDRY_BAD_CHECKPOINTS");
  if (!dir) GTEST_SKIP() << "POREDRY_BAD_CHECKPOINTS not set (tests/python/test_hardening.py sets it)";
  EXPECT_GE(read_corpus(dir, [](const std::string& p) { io::read_checkpoint_h5(p); }), 10);
}
