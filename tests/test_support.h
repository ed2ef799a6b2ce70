#pragma once
// Helpers shared by the GoogleTest files: a per-test scratch folder and a scenario agent's log as
// identification data.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/csv_log.h"
#include "core/enum_names.h"
#include "core/error.h"
#include "core/scenario.h"
#include "solvers/identification_data.h"

namespace mfdc::test {

/// The message of the InputError that parsing `text` as the CSV file `path` throws, or a test
/// failure when none is thrown.
inline std::string CsvParseError(const std::string& text, const std::string& path, const CsvReadOptions& options = {}) {
  try {
    ParseCsvLog(text, path, options);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return {};
}

/// The message of the InputError that f() throws, or "" when it does not throw.
template <typename F>
std::string InputRefusal(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

/// Checks an enum's name table: it lists the values in declaration order from the first (so a value
/// added to the enum and not to the table shows up as a gap), every name is non-empty and unique,
/// and parse and print invert each other.
template <NamedEnum Enum>
void ExpectNameTableRoundTrips() {
  const auto& table = EnumNames<Enum>::kTable;
  for (std::size_t i = 0; i < std::size(table); ++i) {
    const auto& entry = table[i];
    EXPECT_EQ(static_cast<std::size_t>(entry.value), i) << entry.name;
    EXPECT_FALSE(entry.name.empty()) << i;
    EXPECT_EQ(NameOf(entry.value), entry.name);
    EXPECT_EQ(FindEnum<Enum>(entry.name), entry.value) << entry.name;
    for (std::size_t j = 0; j < i; ++j) EXPECT_NE(table[j].name, entry.name) << "entries " << j << " and " << i;
  }
}

/// A scratch folder named after the running test (and the process), removed with its contents.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "mfdc_") {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() / (prefix + info->name() + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  /// The path of `name` inside the folder.
  std::string File(const std::string& name) const { return (path_ / name).string(); }
  /// Writes `text` (bytes as given) to `name` and returns its path.
  std::string Write(const std::string& name, const std::string& text) const {
    const std::string file = File(name);
    std::ofstream(file, std::ios::binary) << text;
    return file;
  }

 private:
  std::filesystem::path path_;
};

/// The first `rows` samples (0: all) of agent `a`'s simulated log as identification data.
inline IdentificationData AgentData(const Scenario& sc, int a, Eigen::Index rows = 0) {
  const Eigen::MatrixXd log = SimulateAgent(sc, a, rows > 0 ? rows : -1);
  const auto& agent = sc.agents[static_cast<size_t>(a)];
  const Eigen::Index n = agent.dynamics.num_states(), k = agent.dynamics.num_inputs(), m = log.rows();
  return {agent.name, sc.sample_time, log.block(0, 1, m, n), log.block(0, 1 + n, m, k), agent.states, agent.inputs};
}

/// Agent `a`'s simulated log over 0 .. t_end as identification data.
inline IdentificationData AgentDataUpTo(const Scenario& sc, int a, double t_end) {
  return AgentData(sc, a, std::llround(t_end / sc.sample_time) + 1);
}

}  // namespace mfdc::test
