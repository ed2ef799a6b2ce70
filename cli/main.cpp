// mfdc: model-free distributed control. See README.md and docs/user-guide.md for the commands.
#include <fmt/core.h>

#include <exception>
#include <map>
#include <new>
#include <string>
#include <string_view>
#include <vector>

#include "cli/commands.h"
#include "cli/help_groups.h"
#include "cli/option_names.h"
#include "cli/options.h"
#include "cli/progress_line.h"
#include "core/echo.h"
#include "mfdc_build_info.h"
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

// What `mfdc --version` prints: the version, the commit and build type at configure time, and
// the optional parts compiled in.
std::string VersionText() {
#ifdef MFDC_HAVE_MPI
  const char* mpi = "yes";
  const char* metis = "yes";  // the distributed layer needs METIS
#else
  const char* mpi = "no";
  const char* metis = "no";
#endif
  return fmt::format("mfdc {} (commit {}, {} build)\nMPI: {}, METIS: {}", MFDC_VERSION, MFDC_GIT_COMMIT,
                     MFDC_BUILD_TYPE, mpi, metis);
}

// A parse error that a typo explains: an unknown subcommand, or an option its subcommand does not
// have, as "did you mean" when a known name is close. Empty when neither applies (CLI11's own
// message is then the better one).
std::string ExplainParseError(CLI::App& app, int argc, char** argv) {
  int i = 1;
  while (i < argc && argv[i][0] == '-') ++i;  // the program's own flags
  if (i == argc) return "";
  const std::string command = argv[i];
  CLI::App* sub = nullptr;
  std::vector<std::string> commands;
  for (auto* s : app.get_subcommands({})) {
    commands.push_back(s->get_name());
    if (s->get_name() == command) sub = s;
  }
  if (sub == nullptr) {
    return fmt::format("unknown command '{}'{}", command, mfdc::cli::DidYouMean(command, commands, ""));
  }
  std::vector<std::string> options;
  for (const auto* o : sub->get_options()) {
    for (const auto& name : o->get_lnames()) options.push_back(name);
  }
  for (int a = i + 1; a < argc; ++a) {
    const std::string_view arg = argv[a];
    if (arg == "--") break;
    if (arg.size() < 3 || arg.substr(0, 2) != "--") continue;
    const size_t equals = arg.find('=');
    const std::string name(arg.substr(2, equals == std::string_view::npos ? std::string_view::npos : equals - 2));
    if (sub->get_option_no_throw("--" + name) != nullptr || app.get_option_no_throw("--" + name) != nullptr) continue;
    return fmt::format("unknown option '--{}' for 'mfdc {}'{}", name, command,
                       mfdc::cli::DidYouMean(name, options, "--"));
  }
  return "";
}

// Parses the command line: -1 to go on, else the exit code (help or version printed: 0; a
// refusal printed: 1).
int Parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return ReportsParseErrors() ? app.exit(e) : 0;
  } catch (const CLI::CallForAllHelp& e) {
    return ReportsParseErrors() ? app.exit(e) : 0;
  } catch (const CLI::CallForVersion& e) {
    return ReportsParseErrors() ? app.exit(e) : 0;
  } catch (const CLI::ParseError& e) {
    if (ReportsParseErrors()) {
      const std::string typo = ExplainParseError(app, argc, argv);
      fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(typo.empty() ? std::string(e.what()) : typo, mfdc::kMaxMessageBytes));
    }
    return 1;
  } catch (const mfdc::Error& e) {  // a value refused by its option's own parser (an enum's table)
    if (ReportsParseErrors()) {
      fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(mfdc::cli::InCommandLineTerms(e.what()), mfdc::kMaxMessageBytes));
    }
    return 1;
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  const MpiRun mpi(&argc, &argv);
  CLI::App app{"mfdc: sparse identification of agent dynamics and distributed consensus control"};
  app.require_subcommand(1);
  app.set_version_flag("--version", VersionText(), "Print the version, commit, build type and optional parts, then exit");
  bool quiet = false;
  app.add_flag("--quiet,-q", quiet, "No progress line on the terminal (also: MFDC_QUIET in the environment)");
  app.fallthrough();  // --quiet may follow the command's name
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
  add(mfdc::cli::AddDesignCommand);
  add(mfdc::cli::AddShowCommand);
  add(mfdc::cli::AddPredictCommand);
  add(mfdc::cli::AddBatchCommand);
  add(mfdc::cli::AddNetworkIdentifyCommand);
  mfdc::cli::GroupOptionsByPurpose(app);
  mfdc::cli::RefuseEmptyNumbers(app);
  if (const int refused = Parse(app, argc, argv); refused >= 0) return refused;
  try {
    for (auto* sub : app.get_subcommands()) {
      const mfdc::cli::ProgressLine progress(sub->get_name(), !quiet && ReportsParseErrors());
      return commands.at(sub)();
    }
  } catch (const mfdc::Error& e) {
    // Echo once more: one printable line, whatever a message took from the input.
    fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(mfdc::cli::InCommandLineTerms(e.what()), mfdc::kMaxMessageBytes));
    return 1;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "mfdc: error: out of memory: the input asks for more than this machine has\n");
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "mfdc: error: {}\n", mfdc::Echo(mfdc::cli::InCommandLineTerms(e.what()), mfdc::kMaxMessageBytes));
    return 1;
  }
  return 1;
}
