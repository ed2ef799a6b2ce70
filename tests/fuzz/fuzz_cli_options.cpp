// libFuzzer target: the command line's option parsing, without running a command. The input is
// split at NUL bytes into argument words (as the kernel hands them over), which CLI11 parses
// against identify's options (cli/option_parsing.cpp: AddIdentifyOptions, AddStreamOptions); the
// parsed options then go through their checks (sizes, the time tolerance, lists), every word
// through the parsers of option values (sizes, number lists), and every --word through the typo
// suggestion main() makes for an unknown option. The checks that need the solvers
// (IdentifyCliOptions::Resolve) are left out: building the solvers with the sanitizers would take
// longer than CI's fuzzing budget. CLI11's own parse errors are not held to the message rule
// (main() passes them through Echo); the parsers' refusals are.
#include <cmath>
#include <string>
#include <vector>

#include "cli/options.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

void Fail(const char* what, const std::string& word) {
  std::fprintf(stderr, "%s: '%s'\n", what, mfdc::Echo(word).c_str());
  std::abort();
}

// The parser, built once (building it is most of the work of a short input); the variables it
// writes are reset before each parse, so that every input is parsed from the defaults.
struct Parser {
  CLI::App app{"mfdc"};
  CLI::App* sub = nullptr;
  std::vector<std::string> logs;
  std::string out;
  mfdc::cli::IdentifyCliOptions identify;
  mfdc::cli::StreamCliOptions stream;
  std::vector<std::string> option_names;

  Parser() {
    app.require_subcommand(1);
    sub = app.add_subcommand("identify", "identify");
    sub->add_option("log", logs, "logs");
    sub->add_option("--out", out, "out");
    mfdc::cli::AddIdentifyOptions(sub, &identify);
    mfdc::cli::AddStreamOptions(sub, &stream);
    mfdc::cli::RefuseEmptyNumbers(app);
    for (const auto* option : sub->get_options())
      for (const auto& name : option->get_lnames()) option_names.push_back(name);
  }
  // Whether `argv` parses.
  bool Parse(std::vector<char*>& argv) {
    logs.clear();
    out.clear();
    identify = {};
    stream = {};
    app.clear();
    try {
      app.parse(static_cast<int>(argv.size()), argv.data());
    } catch (const CLI::ParseError&) {
      return false;
    } catch (const mfdc::InputError&) {  // an enum flag's value, refused by its table while parsing
      return false;
    }
    return true;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  static Parser parser;
  const std::string_view text = fuzz::AsText(data, size);
  std::vector<std::string> words = {"mfdc", "identify"};
  for (std::size_t begin = 0; begin <= text.size() && words.size() < 256;) {
    const std::size_t end = std::min(text.find('\0', begin), text.size());
    words.emplace_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());

  if (parser.Parse(argv)) {
    const cli::IdentifyCliOptions& o = parser.identify;
    fuzz::Refusable("--time-tolerance", text, [&] { static_cast<void>(o.CsvOptions()); });
    fuzz::Refusable("--memory-budget", text, [&] { static_cast<void>(parser.stream.MemoryBudget()); });
    fuzz::Refusable("--block-size", text, [&] { static_cast<void>(parser.stream.BlockSize()); });
    static_cast<void>(o.Canonical());
    for (const auto& name : o.States())
      if (name.empty() || name.front() == ' ' || name.back() == ' ' || name.find(',') != std::string::npos) Fail("bad state name", name);
    static_cast<void>(o.Inputs());
  }

  for (std::size_t i = 2; i < words.size(); ++i) {
    const std::string& w = words[i];
    fuzz::Refusable("--size", text, [&] {
      const std::uint64_t bytes = cli::ParseByteSize("--size", w);
      if (bytes < 1 || bytes > (std::uint64_t{1} << 62)) Fail("size out of range accepted", w);
    });
    fuzz::Refusable("--list", text, [&] {
      for (const double v : cli::ParseNumberList(w, "--list"))
        if (!std::isfinite(v)) Fail("non-finite number accepted", w);
    });
    if (w.rfind("--", 0) == 0) {
      const std::string name = w.substr(2, w.find('=') == std::string::npos ? std::string::npos : w.find('=') - 2);
      const std::string hint = cli::DidYouMean(name, parser.option_names, "--");
      if (!hint.empty() && (hint.rfind("; did you mean '--", 0) != 0 || Echo(hint, hint.size()) != hint)) {
        Fail("typo hint not of its form", hint);
      }
    }
  }
  return 0;
}
