// mfdc: model-free distributed control. See README.md for the commands.
#include <fmt/core.h>

#include <exception>
#include <map>

#include "cli/commands.h"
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
    if (ReportsParseErrors()) fmt::print(stderr, "mfdc: error: {}\n", e.what());
    return 1;
  }
  try {
    for (auto* sub : app.get_subcommands()) return commands.at(sub)();
  } catch (const mfdc::Error& e) {
    fmt::print(stderr, "mfdc: error: {}\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "mfdc: error: {}\n", e.what());
    return 1;
  }
  return 1;
}
