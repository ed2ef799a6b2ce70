#include "core/atomic_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "core/error.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

namespace fs = std::filesystem;

// The names in `folder`, sorted.
std::vector<std::string> Listing(const fs::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(folder)) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST(WriteFileAtomically, WritesTheContentAndCreatesTheFolders) {
  test::TempDir dir;
  const std::string path = (dir.path() / "a" / "b" / "out.json").string();
  WriteFileAtomically(path, std::string("one\0two", 7));
  EXPECT_EQ(ReadWholeFile(path), std::string("one\0two", 7));
  WriteFileAtomically(path, [](std::ostream& out) { out << "replaced"; });
  EXPECT_EQ(ReadWholeFile(path), "replaced");
  EXPECT_EQ(Listing(dir.path() / "a" / "b"), std::vector<std::string>{"out.json"});  // no temporary left
}

TEST(WriteFileAtomically, AFailedWriteKeepsTheOldFileAndLeavesNoTemporary) {
  test::TempDir dir;
  const std::string path = (dir.path() / "out.csv").string();
  WriteFileAtomically(path, "old\n");
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](std::ostream& out) {
                                     out << "half of the new";
                                     throw std::runtime_error("the writer failed");
                                   }),
               std::runtime_error);
  EXPECT_EQ(ReadWholeFile(path), "old\n");
  EXPECT_EQ(Listing(dir.path()), std::vector<std::string>{"out.csv"});
  // A folder where the file should go is refused by name before anything is written.
  fs::create_directories(dir.path() / "taken");
  const std::string m = test::InputRefusal([&] { WriteFileAtomically((dir.path() / "taken").string(), "x"); });
  EXPECT_NE(m.find("taken: is a folder"), std::string::npos) << m;
  EXPECT_EQ(Listing(dir.path()), (std::vector<std::string>{"out.csv", "taken"}));
}

TEST(ReadWholeFile, NamesTheFileItCannotOpen) {
  test::TempDir dir;
  const std::string missing = (dir.path() / "missing.csv").string();
  EXPECT_EQ(test::InputRefusal([&] { ReadWholeFile(missing); }), missing + ": cannot open: No such file or directory");
}

TEST(RemoveStaleTemporaries, RemovesOnlyTheTemporariesOfProcessesThatAreGone) {
  test::TempDir dir;
  const fs::path out = dir.path() / "model.json";
  const auto touch = [](const fs::path& p) { std::ofstream(p) << "x"; };
  // pid_max is at most 2^22 on Linux: no process has a larger id.
  const std::string gone = out.string() + ".tmp.99999999";
  const std::string running = out.string() + ".tmp." + std::to_string(::getpid());
  touch(gone);
  touch(running);
  touch(dir.path() / "other.json.tmp.99999999");  // not a temporary of the paths asked about
  touch(dir.path() / "model.json.tmp.12x");       // not a pid
  touch(out);
  EXPECT_EQ(RemoveStaleTemporaries({out.string()}), 1u);
  std::vector<std::string> kept = {"model.json", "model.json.tmp." + std::to_string(::getpid()), "model.json.tmp.12x",
                                   "other.json.tmp.99999999"};
  std::sort(kept.begin(), kept.end());
  EXPECT_EQ(Listing(dir.path()), kept);
}

TEST(IsSafeFileName, AllowsOnlyNamesThatStayInTheirFolder) {
  for (const char* good : {"a", "osc-1.a_B", "x.csv", "0"}) EXPECT_TRUE(IsSafeFileName(good)) << good;
  EXPECT_TRUE(IsSafeFileName(std::string(100, 'a')));
  for (const char* bad : {"", ".", "..", ".hidden", "a/b", "../x", "/tmp/x", "a b", "a\\b", "caf\xc3\xa9"})
    EXPECT_FALSE(IsSafeFileName(bad)) << bad;
  EXPECT_FALSE(IsSafeFileName(std::string(101, 'a')));
  EXPECT_FALSE(IsSafeFileName(std::string("a\0b", 3)));
}

}  // namespace
}  // namespace mfdc
