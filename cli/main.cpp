// mfdc: model-free distributed control. See README.md for the commands.
#include <fmt/core.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <exception>
#include <map>
#include <new>
#include <string>

#include "cli/commands.h"
#include "core/echo.h"
#include "core/error.h"
#ifdef MFDC_HAVE_MPI
#include "distributed/mpi_context.h"
#endif

namespace {

// MPI for the whole run when a launcher started this process (distributed/mpi_context.h).
struct MpiRun {
  MpiRun(int* argc, char*** argv) {
#ifdef MFDC_HAVE_MPI
    mfdc::MpiContext::Initialize(argc, argv);
#endif
  }
  ~MpiRun() {
#ifdef MFDC_HAVE_MPI
    mfdc::MpiContext::Finalize();
#endif
  }
};

// Large allocations on transparent huge pages. The machines here offer them on request only
// (madvise), and the graph's arrays, Spectra's Krylov basis and their temporaries are plain
// allocations that would otherwise fault in 4 KiB at a time: at 10^6 agents that made `graph`
// about 3x and `verify` about 1.7x slower (README, Benchmarks). glibc's malloc asks for huge
// pages when its tunable glibc.malloc.hugetlb is 1, which it reads only at start-up, so the
// process starts itself once more with it set. Nothing happens when GLIBC_TUNABLES names the
// tunable already (glibc.malloc.hugetlb=0 keeps 4 KiB pages), under valgrind (the new image
// would run outside it) or when the restart fails.
void RestartWithHugePageMalloc(char** argv) {
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables != nullptr && std::strstr(tunables, "glibc.malloc.hugetlb") != nullptr) return;
  const char* preload = std::getenv("LD_PRELOAD");
  if (preload != nullptr && std::strstr(preload, "vgpreload") != nullptr) return;
  std::string value = tunables != nullptr && *tunables != '\0' ? std::string(tunables) + ":" : std::string();
  value += "glibc.malloc.hugetlb=1";
  if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
  execv("/proc/self/exe", argv);
  // Still here: the restart failed; run on as is, the environment as it was.
  if (tunables != nullptr) {
    setenv("GLIBC_TUNABLES", tunables, 1);
  } else {
    unsetenv("GLIBC_TUNABLES");
  }
}

// Under MPI every rank parses the same command line: rank 0 alone reports a parse error.
bool ReportsParseErrors() {
#ifdef MFDC_HAVE_MPI
  return mfdc::MpiContext::Rank() == 0;
#else
  return true;
#endif
}

}  // namespace

int main(int argc, char** argv) {
  RestartWithHugePageMalloc(argv);
  const MpiRun mpi(&argc, &argv);
  CLI::App app{"mfdc: sparse identification of agent dynamics and distributed consensus control"};
  app.require_subcommand(1);
  std::map<CLI::App*, mfdc::cli::Command> commands;
  auto add = [&](mfdc::cli::Command (*make)(CLI::App&)) {
    const size_t before = app.get_subcommands({}).size();
    mfdc::cli::Command run = make(app);
    commands[app.get_subcommands({})[before]] = std::move(run);
  };
  add(mfdc::cli::AddSimulateCommand);
  add(mfdc::cli::AddIdentifyCommand);
  add(mfdc::cli::AddValidateCommand);
  add(mfdc::cli::AddPaperCommand);
  add(mfdc::cli::AddScenarioCommand);
  add(mfdc::cli::AddControlCommand);
  add(mfdc::cli::AddBatchCommand);
  add(mfdc::cli::AddNetworkIdentifyCommand);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return ReportsParseErrors() ? app.exit(e) : 0;
  } catch (const CLI::CallForAllHelp& e) {
    return ReportsParseErrors() ? app.exit(e) : 0;
  } catch (const CLI::ParseError& e) {
    if (ReportsParseErrors()) fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(e.what(), mfdc::kMaxMessageBytes));
    return 1;
  }
  try {
    for (auto* sub : app.get_subcommands()) return commands.at(sub)();
  } catch (const mfdc::Error& e) {
    // Echo once more: one printable line, whatever a message took from the input.
    fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(e.what(), mfdc::kMaxMessageBytes));
    return 1;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "mfdc: error: out of memory: the input asks for more than this machine has\n");
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(e.what(), mfdc::kMaxMessageBytes));
    return 1;
  }
  return 1;
}
