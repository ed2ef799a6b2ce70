// mfdc_mutate: a mutation campaign over every reader and command of the mfdc program.
//
// It takes seed inputs written by mfdc itself (a scenario, a population, logs, models, gains, an
// edge list and a network folder; scripts/mutation-campaign makes them), mutates one input of a
// command per case (byte flips, deletions, truncation, hostile tokens, duplicated keys, deep
// nesting, swapped rows and columns, out-of-range fields), runs the command in a fresh folder of a
// sandbox with a timeout, and classifies the outcome:
//
//   ok        exit 0, outputs written, none holding NaN or inf, stderr printable
//   refused   exit non-zero, the last line of stderr one printable `mfdc: error:` line that names
//             the mutated file (or option), no output file and no temporary left
//   FINDING   anything else: a signal, a timeout, a sanitizer report, a message of several lines
//             or with non-printable bytes or library text, a file written outside the case's
//             output folder, output left on a refusal, NaN/inf in an output, or an input the
//             documentation says must be refused that was accepted
//
// Each finding is copied (inputs, command, stdout, stderr) to the findings folder; a summary of
// cases per target and class is printed and written to <findings>/summary.tsv. Case i of a seed
// is the same mutation on every run (--only I reruns it).
//
// Usage: mfdc_mutate --mfdc BIN --seeds DIR --sandbox DIR --findings DIR [--cases N] [--seed S]
//                    [--timeout SECONDS] [--only CASE] [--keep]
// POSIX only; no dependency but the C++ standard library.

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;

namespace {

using Rng = std::mt19937_64;

std::string ReadFile(const fs::path& path, std::size_t max = std::string::npos) {
  std::ifstream in(path, std::ios::binary);
  std::string text;
  if (max == std::string::npos) {
    std::ostringstream buffer;
    buffer << in.rdbuf();
    return buffer.str();
  }
  text.resize(max);
  in.read(text.data(), static_cast<std::streamsize>(max));
  text.resize(static_cast<std::size_t>(in.gcount()));
  return text;
}

void WriteFile(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

std::size_t Uniform(Rng& rng, std::size_t n) {  // in [0, n)
  if (n == 0) return 0;
  return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng);
}
bool Chance(Rng& rng, double p) { return std::uniform_real_distribution<double>(0, 1)(rng) < p; }

// ---------------------------------------------------------------------------------------------
// Mutations. Each returns a short description; `must_refuse` is set by the ones that put a value
// the documentation (docs/input-rules.md, docs/formats.md) says is refused.

struct Mutation {
  std::string text;
  std::string description;
  bool must_refuse = false;
};

// Hostile tokens, filled at start (the absolute path points into the sandbox so an escape shows).
std::vector<std::string> g_hostile;

void InitHostile(const fs::path& sandbox) {
  g_hostile = {"1e400", "-1e400", "NaN", "nan", "inf", "-inf", "Infinity", "-0", "1e308", "-1e308",
               "1e-320", "4.9e-324", "99999999999999999999", "-99999999999999999999", "-1", "0",
               "1.5", "0x10", "2147483648", "4294967296", "9223372036854775808", "1e7", "", "\"\"",
               "null", "true", "[]", "{}", "[[]]", "{\"a\":1}", "../escape", "../../escape",
               (sandbox / "abs_escape").string(), std::string("a\0b", 3), "\x01\x1b[31m",
               "\xff\xfe", "\xc3\x28", "\xed\xa0\x80", "\xf4\x90\x80\x80", "\r", "\n", "\t", ",",
               "\"", "\\", "#", "agent_99999999999999999999", "\\u0000", "\\ud800", "%s%n",
               "x1^13", "x1^0", "sin(x1", "1e+", "--", "\xef\xbb\xbf", "   "};
}

std::string LongToken(Rng& rng) {
  static const std::size_t sizes[] = {200, 5000, 100000, 1000000};
  return std::string(sizes[Uniform(rng, 4)], "xa9_."[Uniform(rng, 5)]);
}

std::string HostileToken(Rng& rng) {
  if (Chance(rng, 0.08)) return LongToken(rng);
  return g_hostile[Uniform(rng, g_hostile.size())];
}

// Spans of the text that look like a number, a quoted string or a bare word.
struct Span {
  std::size_t begin, end;
};
// With json, numbers and words inside strings are skipped.
std::vector<Span> Tokens(const std::string& text, int kind, bool json = false) {  // 0 number, 1 string, 2 word
  std::vector<Span> spans;
  std::size_t i = 0;
  while (i < text.size()) {
    char c = text[i];
    if (json && kind != 1 && c == '"') {
      std::size_t j = i + 1;
      while (j < text.size() && text[j] != '"') j += text[j] == '\\' ? 2 : 1;
      i = j + 1;
      continue;
    }
    if (kind == 1 && c == '"') {
      std::size_t j = i + 1;
      while (j < text.size() && text[j] != '"') j += text[j] == '\\' ? 2 : 1;
      if (j < text.size()) spans.push_back({i + 1, j});
      i = j + 1;
    } else if (kind == 0 && (std::isdigit(static_cast<unsigned char>(c)) || c == '-')) {
      std::size_t j = i;
      while (j < text.size() && (std::isdigit(static_cast<unsigned char>(text[j])) ||
                                 std::strchr("+-.eE", text[j]) != nullptr))
        ++j;
      if (j > i + (c == '-' ? 1 : 0)) spans.push_back({i, j});
      i = std::max(j, i + 1);
    } else if (kind == 2 && (std::isalpha(static_cast<unsigned char>(c)) || c == '_')) {
      std::size_t j = i;
      while (j < text.size() && (std::isalnum(static_cast<unsigned char>(text[j])) || text[j] == '_')) ++j;
      spans.push_back({i, j});
      i = j;
    } else {
      ++i;
    }
  }
  return spans;
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    lines.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}
std::string JoinLines(const std::vector<std::string>& lines) {
  std::string text;
  for (const auto& line : lines) text += line + "\n";
  return text;
}

std::string Nested(std::size_t depth) { return std::string(depth, '[') + std::string(depth, ']'); }

// One generic mutation, for any file.
void MutateBytes(Rng& rng, Mutation& m) {
  std::string& t = m.text;
  int op = static_cast<int>(Uniform(rng, 14));
  std::size_t at = Uniform(rng, t.size() + 1);
  switch (op) {
    case 0: {  // flip one bit
      if (t.empty()) break;
      at = Uniform(rng, t.size());
      t[at] = static_cast<char>(t[at] ^ (1 << Uniform(rng, 8)));
      m.description += "bit flip at " + std::to_string(at) + "; ";
      break;
    }
    case 1: {  // random byte
      if (t.empty()) break;
      at = Uniform(rng, t.size());
      t[at] = static_cast<char>(Uniform(rng, 256));
      m.description += "byte at " + std::to_string(at) + "; ";
      break;
    }
    case 2: {  // delete a span
      std::size_t n = std::min<std::size_t>(t.size() - std::min(at, t.size()), 1 + Uniform(rng, 64));
      t.erase(std::min(at, t.size()), n);
      m.description += "deleted " + std::to_string(n) + " bytes at " + std::to_string(at) + "; ";
      break;
    }
    case 3: {  // insert a hostile token anywhere
      std::string token = HostileToken(rng);
      t.insert(at, token);
      m.description += "inserted a token of " + std::to_string(token.size()) + " bytes at " + std::to_string(at) + "; ";
      break;
    }
    case 4: {  // truncate
      t.resize(at);
      m.description += "truncated to " + std::to_string(at) + " bytes; ";
      break;
    }
    case 5:
    case 6: {  // replace a number
      auto spans = Tokens(t, 0);
      if (spans.empty()) break;
      Span s = spans[Uniform(rng, spans.size())];
      std::string token = HostileToken(rng);
      t.replace(s.begin, s.end - s.begin, token);
      m.description += "number at " + std::to_string(s.begin) + " replaced; ";
      break;
    }
    case 7: {  // replace a string's content
      auto spans = Tokens(t, 1);
      if (spans.empty()) break;
      Span s = spans[Uniform(rng, spans.size())];
      std::string token = Chance(rng, 0.3) ? LongToken(rng) : HostileToken(rng);
      t.replace(s.begin, s.end - s.begin, token);
      m.description += "string at " + std::to_string(s.begin) + " replaced; ";
      break;
    }
    case 8: {  // replace a word (CSV column names, keys)
      auto spans = Tokens(t, 2);
      if (spans.empty()) break;
      Span s = spans[Uniform(rng, spans.size())];
      std::string token = Chance(rng, 0.3) ? LongToken(rng) : HostileToken(rng);
      t.replace(s.begin, s.end - s.begin, token);
      m.description += "word at " + std::to_string(s.begin) + " replaced; ";
      break;
    }
    case 9: {  // duplicate, delete or swap lines
      auto lines = SplitLines(t);
      if (lines.empty()) break;
      std::size_t a = Uniform(rng, lines.size()), b = Uniform(rng, lines.size());
      int which = static_cast<int>(Uniform(rng, 3));
      if (which == 0) lines.insert(lines.begin() + static_cast<long>(a), lines[a]);
      if (which == 1) lines.erase(lines.begin() + static_cast<long>(a));
      if (which == 2) std::swap(lines[a], lines[b]);
      t = JoinLines(lines);
      m.description += std::string(which == 0 ? "duplicated" : which == 1 ? "deleted" : "swapped") +
                       " line " + std::to_string(a + 1) + "; ";
      break;
    }
    case 10: {  // NUL, control bytes or invalid UTF-8 at a point
      static const char* bytes[] = {"\0", "\x01", "\x1b", "\x7f", "\xff", "\xc0\xaf", "\r"};
      std::size_t k = Uniform(rng, 7);
      t.insert(at, std::string(bytes[k], k == 0 ? 1 : std::strlen(bytes[k])));
      m.description += "control or invalid byte at " + std::to_string(at) + "; ";
      break;
    }
    case 11: {  // empty file, or only a header
      if (Chance(rng, 0.5)) {
        t.clear();
        m.description += "emptied; ";
      } else {
        t = t.substr(0, t.find('\n') == std::string::npos ? t.size() : t.find('\n') + 1);
        m.description += "first line only; ";
      }
      break;
    }
    case 12: {  // CRLF line ends, or a BOM
      if (Chance(rng, 0.5)) {
        std::string out;
        for (char c : t) out += c == '\n' ? std::string("\r\n") : std::string(1, c);
        t = out;
        m.description += "CRLF; ";
      } else {
        t = "\xef\xbb\xbf" + t;
        m.description += "BOM; ";
      }
      break;
    }
    default: {  // repeat a span many times
      std::size_t n = std::min<std::size_t>(t.size() - std::min(at, t.size()), 1 + Uniform(rng, 40));
      std::string span = t.substr(std::min(at, t.size()), n);
      std::size_t times = 2 + Uniform(rng, 2000);
      std::string repeated;
      for (std::size_t i = 0; i < times; ++i) repeated += span;
      t.insert(std::min(at, t.size()), repeated);
      m.description += "span repeated " + std::to_string(times) + " times; ";
      break;
    }
  }
}

// JSON-aware mutations: deep nesting, a duplicated key, and out-of-range fields.
struct FieldRule {
  const char* key;                    // a key as it appears in the file, quoted
  std::vector<const char*> refused;   // values the documentation refuses
  bool top_level = true;              // only the key of the top-level object (a model's "fit" repeats "states")
};

// Depth of brackets at each position, strings skipped (the top-level object's keys are at 1).
std::vector<int> Depths(const std::string& t) {
  std::vector<int> depth(t.size() + 1, 0);
  int d = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < t.size(); ++i) {
    depth[i] = d;
    char c = t[i];
    if (in_string) {
      if (c == '\\') ++i, depth[i < t.size() ? i : t.size()] = d;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') ++d;
    else if (c == ']' || c == '}') --d;
  }
  return depth;
}

bool ReplaceValueOf(std::string& t, const std::string& key, const std::string& value, bool top_level, Rng& rng) {
  std::vector<std::size_t> at;
  std::string quoted = "\"" + key + "\"";
  const std::vector<int> key_depth = Depths(t);
  for (std::size_t p = t.find(quoted); p != std::string::npos; p = t.find(quoted, p + 1))
    if (!top_level || key_depth[p] == 1) at.push_back(p);
  if (at.empty()) return false;
  std::size_t p = at[Uniform(rng, at.size())] + quoted.size();
  p = t.find(':', p);
  if (p == std::string::npos) return false;
  std::size_t begin = p + 1;
  while (begin < t.size() && std::isspace(static_cast<unsigned char>(t[begin]))) ++begin;
  std::size_t end = begin;
  int depth = 0;
  bool in_string = false;
  for (; end < t.size(); ++end) {
    char c = t[end];
    if (in_string) {
      if (c == '\\') ++end;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') ++depth;
    else if (c == ']' || c == '}') {
      if (depth == 0) break;
      --depth;
    } else if (c == ',' && depth == 0) break;
  }
  while (end > begin && std::isspace(static_cast<unsigned char>(t[end - 1]))) --end;
  t.replace(begin, end - begin, value);
  return true;
}

void MutateJson(Rng& rng, Mutation& m, const std::vector<FieldRule>& rules) {
  std::string& t = m.text;
  int op = static_cast<int>(Uniform(rng, 4));
  if (op == 0 && !rules.empty()) {  // a documented range broken
    const FieldRule& rule = rules[Uniform(rng, rules.size())];
    std::string value = rule.refused[Uniform(rng, rule.refused.size())];
    if (ReplaceValueOf(t, rule.key, value, rule.top_level, rng)) {
      m.description += std::string(rule.key) + " = " + value + " (refused by the docs); ";
      m.must_refuse = true;
    }
    return;
  }
  if (op == 1) {  // a key given twice
    auto spans = Tokens(t, 1);
    std::vector<Span> keys;
    for (Span s : spans) {
      std::size_t q = s.end + 1;
      while (q < t.size() && std::isspace(static_cast<unsigned char>(t[q]))) ++q;
      if (q < t.size() && t[q] == ':') keys.push_back(s);
    }
    if (keys.empty()) return;
    Span s = keys[Uniform(rng, keys.size())];
    std::string key = t.substr(s.begin, s.end - s.begin);
    t.insert(s.begin - 1, "\"" + key + "\": 0, ");
    m.description += "key '" + key + "' given twice; ";
    m.must_refuse = true;
    return;
  }
  if (op == 2) {  // deep nesting in place of a value
    static const std::size_t depths[] = {50, 101, 1000, 70000, 200000};
    std::size_t depth = depths[Uniform(rng, 5)];
    auto spans = Tokens(t, 0, true);
    if (spans.empty()) return;
    Span s = spans[Uniform(rng, spans.size())];
    t.replace(s.begin, s.end - s.begin, Nested(depth));
    m.description += "nesting " + std::to_string(depth) + " deep at " + std::to_string(s.begin) + "; ";
    m.must_refuse = depth > 100;
    return;
  }
  // a list grown long: a value repeated inside its list
  std::size_t p = t.find('[', Uniform(rng, t.size() + 1));
  if (p == std::string::npos) return;
  std::size_t e = t.find_first_of(",]", p + 1);
  if (e == std::string::npos) return;
  std::string item = t.substr(p + 1, e - p - 1);
  if (item.find_first_of("[{") != std::string::npos) return;
  std::size_t times = 2 + Uniform(rng, 20000);
  std::string grown;
  for (std::size_t i = 0; i < times; ++i) grown += item + ",";
  t.insert(p + 1, grown);
  m.description += "list item repeated " + std::to_string(times) + " times at " + std::to_string(p) + "; ";
}

// CSV-aware mutations: swapped or duplicated columns, a time step broken, a hostile cell.
void MutateCsv(Rng& rng, Mutation& m, bool is_log) {
  auto lines = SplitLines(m.text);
  if (lines.size() < 3) return;
  std::vector<std::vector<std::string>> cells;
  for (const auto& line : lines) {
    std::vector<std::string> row;
    std::size_t start = 0;
    while (true) {
      std::size_t comma = line.find(',', start);
      row.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    cells.push_back(row);
  }
  std::size_t columns = cells[0].size();
  int op = static_cast<int>(Uniform(rng, 6));
  std::size_t a = Uniform(rng, columns), b = Uniform(rng, columns);
  std::size_t row = 1 + Uniform(rng, cells.size() - 1);
  if (op == 0) {
    for (auto& r : cells)
      if (r.size() == columns) std::swap(r[a], r[b]);
    m.description += "columns " + std::to_string(a) + " and " + std::to_string(b) + " swapped; ";
  } else if (op == 1) {
    for (auto& r : cells)
      if (r.size() == columns) r.push_back(r[a]);
    m.description += "column " + std::to_string(a) + " duplicated; ";
    // a duplicated column name (the first one with a byte order mark is another name)
    if (is_log && cells[0][a].rfind("\xef\xbb\xbf", 0) != 0) m.must_refuse = true;
  } else if (op == 2) {
    std::string token = HostileToken(rng);
    if (a < cells[row].size()) cells[row][a] = token;
    m.description += "cell " + std::to_string(row + 1) + ":" + std::to_string(a + 1) + " replaced; ";
  } else if (op == 3 && is_log) {  // time going back: rows swapped
    std::size_t other = 1 + Uniform(rng, cells.size() - 1);
    if (other != row && !cells[row].empty() && !cells[other].empty() && cells[row][0] != cells[other][0]) {
      std::swap(cells[row], cells[other]);
      m.description += "rows " + std::to_string(row + 1) + " and " + std::to_string(other + 1) + " swapped; ";
      m.must_refuse = true;
    }
  } else if (op == 4) {  // many columns
    std::size_t extra = 1 + Uniform(rng, Chance(rng, 0.5) ? 60 : 3000);
    for (std::size_t r = 0; r < cells.size(); ++r)
      for (std::size_t k = 0; k < extra; ++k) cells[r].push_back(r == 0 ? "c" + std::to_string(k) : "0.5");
    m.description += std::to_string(extra) + " columns added; ";
  } else {  // the header's names hostile
    std::string token = HostileToken(rng);
    cells[0][a] = token;
    m.description += "header field " + std::to_string(a + 1) + " replaced; ";
  }
  std::string out;
  for (const auto& r : cells) {
    for (std::size_t k = 0; k < r.size(); ++k) out += (k ? "," : "") + r[k];
    out += "\n";
  }
  m.text = out;
}

// ---------------------------------------------------------------------------------------------
// Targets: one reader reached through one command.

enum class Kind { kLog, kModel, kScenario, kPopulation, kEdges, kNetworkJson, kGains, kOption };

struct Target {
  std::string name;
  Kind kind;
  // Copies the inputs into `in`, returns the path of the file to mutate (relative to the case
  // folder) and fills the command (paths relative to the case folder).
  std::function<std::string(const fs::path& seeds, const fs::path& in, std::vector<std::string>& args)> setup;
  bool batch = false;  // refusals are per log, in out/summary.csv
};

void CopyTree(const fs::path& from, const fs::path& to) {
  fs::create_directories(to);
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
}

std::vector<Target> MakeTargets() {
  std::vector<Target> t;
  auto log = [](const fs::path& seeds, const fs::path& in) {
    fs::copy_file(seeds / "logs/pump.csv", in / "pump.csv");
    return std::string("in/pump.csv");
  };
  auto model = [](const fs::path& seeds, const fs::path& in) {
    fs::copy_file(seeds / "models/pump.json", in / "pump.json");
    return std::string("in/pump.json");
  };
  const std::vector<std::string> quick = {"--t-end", "1", "--step", "0.01"};
  t.push_back({"identify/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 auto f = log(s, in);
                 a = {"identify", f, "--out", "out/model.json"};
                 return f;
               }});
  t.push_back({"identify-stream/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 auto f = log(s, in);
                 a = {"identify", "--stream", "--block-size", "4K", f, "--out", "out/model.json"};
                 return f;
               }});
  t.push_back({"identify-weak/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 auto f = log(s, in);
                 a = {"identify", "--formulation", "weak", "--library", "poly:1-2", f, "--out", "out/model.json"};
                 return f;
               }});
  t.push_back({"validate/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 model(s, in);
                 auto f = log(s, in);
                 a = {"validate", "in/pump.json", f, "--plot", "out/plot.png"};
                 return f;
               }});
  t.push_back({"validate/model", Kind::kModel, [=](auto& s, auto& in, auto& a) {
                 log(s, in);
                 auto f = model(s, in);
                 a = {"validate", f, "in/pump.csv", "--plot", "out/plot.png"};
                 return f;
               }});
  t.push_back({"show/model", Kind::kModel, [=](auto& s, auto& in, auto& a) {
                 auto f = model(s, in);
                 a = {"show", f};
                 return f;
               }});
  t.push_back({"predict/model", Kind::kModel, [=](auto& s, auto& in, auto& a) {
                 auto f = model(s, in);
                 a = {"predict", f, "--x0", "1,0", "--input-const", "0.5", "--t-end", "1", "--out", "out/pred.csv"};
                 return f;
               }});
  t.push_back({"predict/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 model(s, in);
                 auto f = log(s, in);
                 a = {"predict", "in/pump.json", "--x0", "1,0", "--input", f, "--out", "out/pred.csv"};
                 return f;
               }});
  t.push_back({"simulate/scenario", Kind::kScenario, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 a = {"simulate", "--scenario", "in/scen.json", "--out", "out/logs"};
                 return std::string("in/scen.json");
               }});
  t.push_back({"simulate/population", Kind::kPopulation, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "pop.json", in / "pop.json");
                 a = {"simulate", "--scenario", "in/pop.json", "--out", "out/logs"};
                 return std::string("in/pop.json");
               }});
  t.push_back({"scenario/base", Kind::kScenario, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 a = {"scenario", "--agents", "3", "--base", "in/scen.json", "--out", "out/pop.json"};
                 return std::string("in/scen.json");
               }});
  t.push_back({"control/scenario", Kind::kScenario, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 CopyTree(s / "models", in / "models");
                 a = {"control", "--scenario", "in/scen.json", "--models", "in/models", "--out", "out/ctl"};
                 a.insert(a.end(), quick.begin(), quick.end());
                 return std::string("in/scen.json");
               }});
  t.push_back({"control/population", Kind::kPopulation, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "pop.json", in / "pop.json");
                 a = {"control", "--scenario", "in/pop.json", "--dynamics", "true", "--out", "out/ctl"};
                 a.insert(a.end(), quick.begin(), quick.end());
                 return std::string("in/pop.json");
               }});
  t.push_back({"control/model", Kind::kModel, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 CopyTree(s / "models", in / "models");
                 fs::remove(in / "models/summary.csv");
                 a = {"control", "--scenario", "in/scen.json", "--models", "in/models", "--out", "out/ctl"};
                 a.insert(a.end(), quick.begin(), quick.end());
                 return std::string("in/models/pump.json");
               }});
  t.push_back({"control/gains", Kind::kGains, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 fs::copy_file(s / "design/gains.json", in / "gains.json");
                 a = {"control", "--scenario", "in/scen.json", "--gains", "in/gains.json", "--out", "out/ctl"};
                 a.insert(a.end(), quick.begin(), quick.end());
                 return std::string("in/gains.json");
               }});
  t.push_back({"control/graph", Kind::kEdges, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 CopyTree(s / "models", in / "models");
                 fs::copy_file(s / "net/graph.csv", in / "graph.csv");
                 a = {"control", "--scenario", "in/scen.json", "--models", "in/models", "--graph", "in/graph.csv",
                      "--out", "out/ctl"};
                 a.insert(a.end(), quick.begin(), quick.end());
                 return std::string("in/graph.csv");
               }});
  t.push_back({"control-logs/scenario", Kind::kScenario, [=](auto& s, auto& in, auto& a) {
                 fs::copy_file(s / "scen.json", in / "scen.json");
                 CopyTree(s / "models", in / "models");
                 a = {"control", "--scenario", "in/scen.json", "--models", "in/models", "--excitation", "0.5",
                      "--logs", "out/net", "--out", "out/ctl"};
                 a.insert(a.end(), quick.begin(), quick.end());
                 return std::string("in/scen.json");
               }});
  t.push_back({"design/model", Kind::kModel, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "models", in / "models");
                 fs::remove(in / "models/summary.csv");
                 a = {"design", "--models", "in/models", "--out", "out/design"};
                 return std::string("in/models/fan.json");
               }});
  t.push_back({"design-robust/model", Kind::kModel, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "models", in / "models");
                 fs::remove(in / "models/summary.csv");
                 a = {"design", "--models", "in/models", "--design", "robust", "--out", "out/design"};
                 return std::string("in/models/valve.json");
               }});
  t.push_back({"design/graph", Kind::kEdges, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "models", in / "models");
                 fs::remove(in / "models/summary.csv");
                 fs::copy_file(s / "named_graph.csv", in / "graph.csv");
                 a = {"design", "--models", "in/models", "--graph", "in/graph.csv", "--out", "out/design"};
                 return std::string("in/graph.csv");
               }});
  t.push_back({"batch/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "logs", in / "logs");
                 a = {"batch", "in/logs", "--jobs", "1", "--out", "out/models"};
                 return std::string("in/logs/fan.csv");
               },
               true});
  t.push_back({"network-identify/log", Kind::kLog, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "net", in / "net");
                 a = {"network-identify", "--logs", "in/net", "--out", "out/nid"};
                 return std::string("in/net/agent_1.csv");
               }});
  t.push_back({"network-identify/network.json", Kind::kNetworkJson, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "net", in / "net");
                 a = {"network-identify", "--logs", "in/net", "--out", "out/nid"};
                 return std::string("in/net/network.json");
               }});
  t.push_back({"network-identify/truth", Kind::kEdges, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "net", in / "net");
                 fs::copy_file(s / "net/graph.csv", in / "truth.csv");
                 a = {"network-identify", "--logs", "in/net", "--truth", "in/truth.csv", "--out", "out/nid"};
                 return std::string("in/truth.csv");
               }});
  t.push_back({"network-identify/candidates", Kind::kEdges, [=](auto& s, auto& in, auto& a) {
                 CopyTree(s / "net", in / "net");
                 fs::copy_file(s / "net/graph.csv", in / "cand.csv");
                 a = {"network-identify", "--logs", "in/net", "--candidates", "in/cand.csv", "--out", "out/nid"};
                 return std::string("in/cand.csv");
               }});
  t.push_back({"options", Kind::kOption, nullptr});
  return t;
}

// Command lines whose option values are replaced by hostile tokens: {args..., with the value to
// mutate written as @}. A refusal must name the option.
struct OptionCase {
  std::string option;
  std::vector<std::string> args;
};
std::vector<OptionCase> MakeOptionCases() {
  std::vector<OptionCase> c;
  auto id = [&](const std::string& opt) {
    c.push_back({opt, {"identify", "in/pump.csv", opt, "@", "--out", "out/model.json"}});
  };
  for (const char* o : {"--library", "--threshold", "--t-end", "--time-tolerance", "--max-sweeps", "--ridge",
                        "--sg-window", "--sg-order", "--states", "--inputs", "--time", "--optimizer", "--alpha",
                        "--weak-window", "--memory-budget", "--block-size", "--ensemble-replicates",
                        "--refine-segment", "--alpha-path", "--l1-ratio"})
    id(o);
  auto ctl = [&](const std::string& opt) {
    c.push_back({opt, {"control", "--scenario", "in/scen.json", "--models", "in/models", opt, "@", "--out",
                       "out/ctl", "--t-end", "1", "--step", "0.01"}});
  };
  for (const char* o : {"--graph", "--gain", "--coupling-factor", "--leader", "--reference", "--every",
                        "--excitation", "--integral-weight"})
    ctl(o);
  c.push_back({"--t-end", {"control", "--scenario", "in/scen.json", "--models", "in/models", "--t-end", "@",
                           "--out", "out/ctl"}});
  c.push_back({"--step", {"control", "--scenario", "in/scen.json", "--models", "in/models", "--t-end", "1",
                          "--step", "@", "--out", "out/ctl"}});
  for (const char* o : {"--x0", "--input-const", "--t-end", "--step", "--substeps"}) {
    std::vector<std::string> a = {"predict", "in/pump.json", "--x0", "1,0", "--input-const", "0.5", "--t-end", "1",
                                  "--out", "out/pred.csv"};
    auto it = std::find(a.begin(), a.end(), o);
    if (it != a.end()) *(it + 1) = "@";
    else a.insert(a.end() - 2, {o, "@"});
    c.push_back({o, a});
  }
  for (const char* o : {"--agents", "--spread", "--seed"}) {
    std::vector<std::string> a = {"scenario", "--agents", "3", "--base", "in/scen.json", "--out", "out/pop.json"};
    auto it = std::find(a.begin(), a.end(), o);
    if (it != a.end()) *(it + 1) = "@";
    else a.insert(a.end() - 2, {o, "@"});
    c.push_back({o, a});
  }
  for (const char* o : {"--graph", "--leader", "--confidence", "--coupling-factor"})
    c.push_back({o, {"design", "--models", "in/models", o, "@", "--out", "out/design"}});
  for (const char* o : {"--candidates", "--shared", "--coupling", "--threshold", "--sg-window"})
    c.push_back({o, {"network-identify", "--logs", "in/net", o, "@", "--out", "out/nid"}});
  for (const char* o : {"--glob", "--jobs", "--library"})
    c.push_back({o, {"batch", "in/logs", o, "@", "--out", "out/models"}});
  return c;
}

std::vector<FieldRule> RulesFor(Kind kind) {
  switch (kind) {
    case Kind::kScenario:
      return {{"substeps", {"0", "-1", "1.5", "1001", "1e7", "1e308", "\"2\""}},
              {"seed", {"-1", "0.5", "1e30", "\"1\""}, false},
              {"identification", {"{\"t_end\": -3}", "{\"t_end\": 0}", "{\"t_end\": 1e300}"}},
              {"sample_time", {"0", "-0.05", "-0", "1e-300"}},
              {"duration", {"-10", "0", "1e300"}},
              {"name", {"\"../escape\"", "\"\"", "\"a/b\"", "\".hidden\"", "\"a\\nb\"", "\"a\\u0000b\"", "7"}, false},
              {"format", {"\"mfdc-scenario/2\"", "1", "\"\""}},
              {"A", {"[]", "[[1, 2]]", "[[1e400]]", "\"A\""}, false},
              {"x0", {"[1]", "[1, 2, 3]", "\"x\""}, false}};
    case Kind::kPopulation:
      return {{"count", {"0", "-1", "1.5", "2147483648", "1e3", "\"4\""}, false},
              {"seed", {"-1", "0.5", "18446744073709551616"}, false},
              {"spread", {"\"a\"", "[]"}, false},
              {"substeps", {"0", "1.5", "1001"}}};
    case Kind::kModel:
      return {{"format", {"\"mfdc-model/9\"", "1"}},
              {"states", {"[]", "[\"x1\", \"x1\"]", "[\"../x\"]", "[1, 2]", "\"x1\""}},
              {"inputs", {"[\"x1\"]", "[\"u\", \"u\"]", "[\"a b\"]"}},
              {"terms", {"[\"x1^13\"]", "[\"x1*x1\"]", "[\"x9\"]", "[\"sin(u)\"]", "[\"x1^0\"]", "[\"x2*x1\"]"}},
              {"kind", {"\"other\"", "3"}}};
    case Kind::kGains:
      return {{"format", {"\"mfdc-gains/9\"", "3"}}, {"protocol", {"\"bogus\"", "7"}}};
    case Kind::kNetworkJson:
      return {{"agents", {"-1", "0", "1.5", "99999999999", "\"3\""}}};
    default:
      return {};
  }
}

// ---------------------------------------------------------------------------------------------
// Running one case.

struct RunResult {
  int exit_code = -1;   // when exited
  int signal = 0;       // when killed by a signal
  bool timed_out = false;
  double seconds = 0;
};

RunResult Run(const std::vector<std::string>& argv, const fs::path& cwd, const fs::path& out_path,
              const fs::path& err_path, double timeout) {
  RunResult r;
  auto start = std::chrono::steady_clock::now();
  pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    if (chdir(cwd.c_str()) != 0) _exit(126);
    int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int null = open("/dev/null", O_RDONLY);
    dup2(null, 0);
    dup2(out, 1);
    dup2(err, 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  setpgid(pid, pid);
  int status = 0;
  while (true) {
    pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (elapsed > timeout) {
      kill(-pid, SIGKILL);
      waitpid(pid, &status, 0);
      r.timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(elapsed < 0.2 ? 2 : 20));
  }
  kill(-pid, SIGKILL);  // anything the command left running in its group
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!r.timed_out) {
    if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  }
  return r;
}

// Every regular file (and symlink) under root: path -> size and modification time.
std::map<std::string, std::pair<std::uintmax_t, std::int64_t>> Snapshot(const fs::path& root) {
  std::map<std::string, std::pair<std::uintmax_t, std::int64_t>> files;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root, fs::directory_options::skip_permission_denied, ec);
       it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (ec) break;
    struct stat st;
    if (lstat(it->path().c_str(), &st) != 0) continue;
    if (S_ISDIR(st.st_mode)) {
      files[it->path().string() + "/"] = {0, 0};
      continue;
    }
    files[it->path().string()] = {static_cast<std::uintmax_t>(st.st_size),
                                  static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec};
  }
  return files;
}

// Printable: UTF-8 well formed, no control bytes but tab.
bool Printable(const std::string& line) {
  for (std::size_t i = 0; i < line.size();) {
    unsigned char c = static_cast<unsigned char>(line[i]);
    if (c < 0x80) {
      if ((c < 0x20 && c != '\t') || c == 0x7f) return false;
      ++i;
      continue;
    }
    std::size_t n = c >= 0xf0 && c <= 0xf4 ? 4 : c >= 0xe0 ? 3 : c >= 0xc2 && c < 0xe0 ? 2 : 0;
    if (n == 0 || i + n > line.size()) return false;
    std::uint32_t cp = n == 2 ? (c & 0x1f) : n == 3 ? (c & 0x0f) : (c & 0x07);
    for (std::size_t k = 1; k < n; ++k) {
      unsigned char d = static_cast<unsigned char>(line[i + k]);
      if ((d & 0xc0) != 0x80) return false;
      cp = (cp << 6) | (d & 0x3f);
    }
    if ((n == 3 && (cp < 0x800 || (cp >= 0xd800 && cp <= 0xdfff))) || (n == 4 && (cp < 0x10000 || cp > 0x10ffff)))
      return false;
    i += n;
  }
  return true;
}

const char* kLibraryText[] = {"json.exception", "stoll", "stoi", "stod", "stoul", "bad_alloc", "basic_string",
                              "std::", "terminate called", "what():", "vector::", "Assertion", "Segmentation",
                              "AddressSanitizer", "runtime error:", "LeakSanitizer", "parse_error", "type_error",
                              "out_of_range", "CLI11", "Eigen"};

// A NaN or infinity written as a token of an output (JSON or CSV).
bool HasNonFinite(const std::string& text) {
  static const char* words[] = {"nan", "inf", "infinity"};
  std::string lower = text;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* w : words) {
    std::size_t n = std::strlen(w);
    for (std::size_t p = lower.find(w); p != std::string::npos; p = lower.find(w, p + 1)) {
      bool left = p == 0 || std::strchr(",:[ \t\n-+", lower[p - 1]) != nullptr;
      bool right = p + n == lower.size() || std::strchr(",]} \t\n\r", lower[p + n]) != nullptr;
      if (left && right) return true;
    }
  }
  return false;
}

std::string Escape(const std::string& s, std::size_t max);

struct Outcome {
  std::string klass;  // ok, refused, or a finding's class
  std::string detail;
};

bool IsFinding(const std::string& klass) { return klass != "ok" && klass != "refused"; }

struct Case {
  std::string target;
  std::vector<std::string> args;  // after the program
  std::string mutated;            // relative to the case folder
  Mutation mutation;
  std::string option;             // for option cases
  std::string option_value;
  std::string option_value_raw;  // the value whatever its length
  bool batch = false;
};

Outcome Classify(const Case& c, const RunResult& r, const fs::path& dir, const std::string& out_text,
                 const std::string& err_text, const std::vector<std::string>& outside,
                 const std::vector<std::string>& temporaries, const std::vector<fs::path>& outputs) {
  auto lines = SplitLines(err_text);
  if (r.signal) return {"crash", "signal " + std::to_string(r.signal)};
  if (r.timed_out) return {"timeout", ""};
  for (const char* bad : {"AddressSanitizer", "runtime error:", "LeakSanitizer"})
    if (err_text.find(bad) != std::string::npos) return {"sanitizer", bad};
  if (!outside.empty()) return {"outside-write", outside.front()};
  if (!temporaries.empty()) return {"temporary-left", temporaries.front()};
  for (const auto& line : lines)
    if (!Printable(line)) return {"message-unprintable", ""};
  if (err_text.size() > 4000 && r.exit_code != 0) return {"message-long", std::to_string(err_text.size()) + " bytes"};
  for (const char* bad : kLibraryText)
    if (err_text.find(bad) != std::string::npos) return {"message-library-text", bad};
  std::string name = c.option.empty() ? fs::path(c.mutated).filename().string() : c.option;
  if (c.target == "show/model")
    for (const auto& line : SplitLines(out_text))
      if (!Printable(line)) return {"stdout-unprintable", line.substr(0, 200)};
  if (r.exit_code != 0) {
    fs::path summary = dir / "out/models/summary.csv";
    if (c.batch && fs::exists(summary)) {  // per-log refusals are rows of summary.csv, a line each on stderr
      std::string text = ReadFile(summary);
      for (const auto& row : SplitLines(text))
        if (!Printable(row)) return {"summary-unprintable", ""};
      if (c.option.empty() && text.find(name) == std::string::npos) return {"message-unnamed", "summary lacks " + name};
      return {"refused", ""};
    }
    if (lines.empty()) return {"message-missing", ""};
    std::size_t errors = 0;
    for (const auto& line : lines) errors += line.rfind("mfdc: error:", 0) == 0;
    if (errors != 1 || lines.back().rfind("mfdc: error:", 0) != 0)
      return {"message-multiline", lines.back().substr(0, 200)};
    for (const auto& line : lines)
      if (line.rfind("mfdc: error:", 0) != 0 && line.rfind("mfdc: note:", 0) != 0 &&
          line.rfind("mfdc: warning:", 0) != 0)
        return {"message-multiline", line.substr(0, 200)};
    if (lines.back().size() > 1200) return {"message-long", std::to_string(lines.back().size()) + " bytes"};
    // The file may be named by its folder (a models or logs folder).
    std::string folder = fs::path(c.mutated).parent_path().filename().string();
    // A message may name another input the mutation made wrong (a model file a renamed agent
    // lacks), or for an option the value given (a file that is not there).
    const std::string& last = lines.back();
    bool named = last.find(name) != std::string::npos ||
                 (c.option.empty() && folder != "in" && last.find(folder) != std::string::npos) ||
                 last.find((dir / "in").string() + "/") != std::string::npos ||
                 (!c.option_value.empty() && (last.find(c.option_value) != std::string::npos ||
                                             last.find(Escape(c.option_value.substr(0, 40), 40)) != std::string::npos));
    // A model named by its stem (design and control name agents so), a refused value at the start,
    // or an option of the command line that the message points to (--step when the closed loop
    // a mutated scenario gives is too fast for it).
    const std::string stem = fs::path(c.mutated).stem().string();
    if (!named && !stem.empty()) named = last.find("'" + stem + "'") != std::string::npos;
    if (!named && !c.option.empty()) named = last.rfind("mfdc: error: " + Escape(c.option_value_raw, 40) + ":", 0) == 0;
    if (!named && !c.option.empty() && !c.option_value_raw.empty() && c.option_value_raw.size() <= 40)
      named = last.find("'" + Escape(c.option_value_raw, 40) + "'") != std::string::npos;
    for (const auto& a : c.args)
      if (!named && a.size() > 2 && a.rfind("--", 0) == 0) named = last.find(a + " ") != std::string::npos || last.find(a + ":") != std::string::npos;
    if (!named) return {"message-unnamed", lines.back().substr(0, 300)};
    // A failed run's report (metrics.json or network_metrics.json with a status other than ok) is
    // documented output of a refusal (docs/formats.md), with the trajectories it describes; anything
    // else left is partial output.
    bool report = false;
    for (const auto& path : outputs) {
      const std::string text = ReadFile(path, 1 << 20);
      report = report || (path.filename().string().find("metrics.json") != std::string::npos &&
                          text.find("\"status\"") != std::string::npos &&
                          text.find("\"status\": \"ok\"") == std::string::npos);
    }
    if (!report && !outputs.empty()) return {"partial-output", outputs.front().string()};
    return {"refused", ""};
  }
  // exit 0
  bool writes = c.target != "show/model" && c.target.rfind("validate", 0) != 0;
  if (writes && outputs.empty()) return {"no-output", ""};
  for (const auto& path : outputs) {
    if (path.extension() == ".png") continue;
    std::string text = ReadFile(path, 8 << 20);
    if (path.extension() == ".csv") text.erase(0, text.find('\n') == std::string::npos ? text.size() : text.find('\n'));  // column names
    if (HasNonFinite(text)) return {"nonfinite-output", path.string()};
  }
  if (c.mutation.must_refuse) return {"garbage-accepted", c.mutation.description};
  return {"ok", ""};
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

std::string Escape(const std::string& s, std::size_t max) {
  std::string out;
  for (unsigned char ch : s.substr(0, max)) {
    if (ch < 0x20 || ch >= 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", ch);
      out += buf;
    } else {
      out += static_cast<char>(ch);
    }
  }
  return s.size() > max ? out + "..." : out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string mfdc, seeds_arg, sandbox_arg, findings_arg;
  std::size_t cases = 1000;
  std::uint64_t seed = 1;
  double timeout = 20;
  long only = -1;
  bool keep = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "mfdc_mutate: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--mfdc") mfdc = next();
    else if (a == "--seeds") seeds_arg = next();
    else if (a == "--sandbox") sandbox_arg = next();
    else if (a == "--findings") findings_arg = next();
    else if (a == "--cases") cases = std::stoul(next());
    else if (a == "--seed") seed = std::stoull(next());
    else if (a == "--timeout") timeout = std::stod(next());
    else if (a == "--only") only = std::stol(next());
    else if (a == "--keep") keep = true;
    else {
      std::cerr << "usage: mfdc_mutate --mfdc BIN --seeds DIR --sandbox DIR --findings DIR [--cases N] "
                   "[--seed S] [--timeout SECONDS] [--only CASE] [--keep]\n";
      return 2;
    }
  }
  if (mfdc.empty() || seeds_arg.empty() || sandbox_arg.empty() || findings_arg.empty()) {
    std::cerr << "mfdc_mutate: --mfdc, --seeds, --sandbox and --findings are required\n";
    return 2;
  }
  const fs::path seeds = fs::absolute(seeds_arg);
  const fs::path sandbox = fs::absolute(sandbox_arg);
  const fs::path findings = fs::absolute(findings_arg);
  mfdc = fs::absolute(mfdc).string();
  fs::create_directories(sandbox);
  fs::create_directories(findings);
  InitHostile(sandbox);
  const auto targets = MakeTargets();
  const auto option_cases = MakeOptionCases();

  // cases per target and class
  std::map<std::string, std::map<std::string, std::size_t>> table;
  std::set<std::string> classes = {"ok", "refused"};
  std::map<std::string, std::size_t> finding_count;
  std::size_t total_findings = 0;
  auto campaign_start = std::chrono::steady_clock::now();

  for (std::size_t index = 0; index < cases; ++index) {
    if (only >= 0 && index != static_cast<std::size_t>(only)) continue;
    Rng rng(seed * 0x9e3779b97f4a7c15ULL + index * 0xbf58476d1ce4e5b9ULL + 1);
    rng.discard(3);
    // One case in eight mutates an option (the last target), the others a file.
    const Target& target = Chance(rng, 0.125) ? targets.back() : targets[Uniform(rng, targets.size() - 1)];
    fs::path dir = sandbox / ("case" + std::to_string(index));
    fs::remove_all(dir);
    fs::create_directories(dir / "in");
    fs::create_directories(dir / "out");
    fs::create_directories(dir / "cwd");
    Case c;
    c.target = target.name;
    c.batch = target.batch;
    if (target.kind == Kind::kOption) {
      const OptionCase& oc = option_cases[Uniform(rng, option_cases.size())];
      c.target = "options/" + oc.args[0];
      c.option = oc.option;
      fs::copy_file(seeds / "logs/pump.csv", dir / "in/pump.csv");
      fs::copy_file(seeds / "models/pump.json", dir / "in/pump.json");
      fs::copy_file(seeds / "scen.json", dir / "in/scen.json");
      CopyTree(seeds / "models", dir / "in/models");
      fs::remove(dir / "in/models/summary.csv");
      CopyTree(seeds / "logs", dir / "in/logs");
      CopyTree(seeds / "net", dir / "in/net");
      std::string value = HostileToken(rng);
      if (Chance(rng, 0.2)) value = "1" + value;
      if (value.find('\0') != std::string::npos) value = value.substr(0, value.find('\0'));  // argv cannot hold NUL
      if (value.size() > 100000) value.resize(100000);  // nor an argument past 128 KiB
      c.mutation.description = "option " + oc.option + " = " + Escape(value, 80);
      c.args = oc.args;
      c.option_value = value.size() >= 2 ? value : "";
      c.option_value_raw = value;
      c.batch = oc.args[0] == "batch";
      for (auto& a : c.args)
        if (a == "@") a = value;
    } else {
      c.mutated = target.setup(seeds, dir / "in", c.args);
      c.mutation.text = ReadFile(dir / c.mutated);
      std::size_t rounds = 1 + (Chance(rng, 0.3) ? Uniform(rng, 3) : 0);
      bool json = target.kind != Kind::kLog && target.kind != Kind::kEdges;
      for (std::size_t k = 0; k < rounds; ++k) {
        double p = Uniform(rng, 100) / 100.0;
        if (json && p < 0.45) MutateJson(rng, c.mutation, RulesFor(target.kind));
        else if (!json && p < 0.4) MutateCsv(rng, c.mutation, target.kind == Kind::kLog);
        else MutateBytes(rng, c.mutation);
        if (c.mutation.must_refuse) break;  // a later mutation could make it valid again
      }
      WriteFile(dir / c.mutated, c.mutation.text);
    }
    std::vector<std::string> argv_full = {mfdc, "-q"};
    for (auto& a : c.args) {
      // paths relative to the case folder, the command running in its cwd/ subfolder
      if (a.rfind("in/", 0) == 0 || a.rfind("out/", 0) == 0) a = (dir / a).string();
      argv_full.push_back(a);
    }
    auto before = Snapshot(sandbox);
    RunResult r = Run(argv_full, dir / "cwd", dir / "stdout", dir / "stderr", timeout);
    auto after = Snapshot(sandbox);
    std::vector<std::string> outside, temporaries;
    std::vector<fs::path> outputs;
    const std::string out_prefix = (dir / "out").string() + "/";
    for (const auto& [path, stat] : after) {
      bool in_out = path.rfind(out_prefix, 0) == 0;
      if (path.back() != '/' && fs::path(path).filename().string().find(".tmp") != std::string::npos)
        temporaries.push_back(path);
      if (in_out) {
        if (path.back() != '/') outputs.push_back(path);
        continue;
      }
      if (path == (dir / "stdout").string() || path == (dir / "stderr").string()) continue;
      auto it = before.find(path);
      if (it == before.end() || it->second != stat) outside.push_back(path);
    }
    for (const auto& [path, stat] : before)
      if (!after.count(path) && path.rfind(out_prefix, 0) != 0) outside.push_back("removed " + path);
    std::string out_text = ReadFile(dir / "stdout", 2 << 20);
    std::string err_text = ReadFile(dir / "stderr", 2 << 20);
    Outcome o = Classify(c, r, dir, out_text, err_text, outside, temporaries, outputs);
    table[c.target][o.klass]++;
    classes.insert(o.klass);
    if (IsFinding(o.klass)) {
      ++total_findings;
      std::size_t n = ++finding_count[o.klass];
      std::cout << "FINDING " << o.klass << " case " << index << " " << c.target << ": "
                << Escape(c.mutation.description, 200) << " | " << Escape(o.detail, 200) << " | "
                << Escape(SplitLines(err_text).empty() ? "" : SplitLines(err_text).back(), 300) << "\n";
      if (n <= 30) {
        fs::path keep_dir = findings / (o.klass + "-s" + std::to_string(seed) + "-" + std::to_string(index));
        fs::remove_all(keep_dir);
        fs::create_directories(keep_dir);
        std::error_code ec;
        fs::copy(dir / "in", keep_dir / "in", fs::copy_options::recursive, ec);
        std::ofstream cmd(keep_dir / "command.sh");
        cmd << "# " << c.target << "; " << Escape(c.mutation.description, 400) << "\n# class " << o.klass << ": "
            << Escape(o.detail, 400) << "\n# exit " << r.exit_code << ", signal " << r.signal << ", "
            << r.seconds << " s\n# rerun: mfdc_mutate ... --seed " << seed << " --only " << index << "\n";
        for (const auto& a : argv_full) cmd << Quote(a) << " ";
        cmd << "\n";
        WriteFile(keep_dir / "stderr", err_text);
        WriteFile(keep_dir / "stdout", out_text.substr(0, 20000));
      }
    }
    // Escapes are removed so the next case starts from a clean sandbox.
    for (const auto& entry : fs::directory_iterator(sandbox))
      if (entry.path().filename().string().rfind("case", 0) != 0) fs::remove_all(entry.path());
    if (!keep) fs::remove_all(dir);
    if ((index + 1) % 500 == 0) {
      double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - campaign_start).count();
      std::cerr << "mfdc_mutate: " << index + 1 << " of " << cases << " cases, " << total_findings
                << " findings, " << s << " s\n";
    }
  }

  // Summary table.
  std::vector<std::string> cols(classes.begin(), classes.end());
  std::stable_partition(cols.begin(), cols.end(), [](const std::string& k) { return !IsFinding(k); });
  std::ostringstream tsv;
  tsv << "target\tcases";
  for (const auto& k : cols) tsv << "\t" << k;
  tsv << "\n";
  std::map<std::string, std::size_t> column_total;
  std::size_t all = 0;
  for (const auto& [name, counts] : table) {
    std::size_t n = 0;
    for (const auto& [k, v] : counts) n += v;
    all += n;
    tsv << name << "\t" << n;
    for (const auto& k : cols) {
      auto it = counts.find(k);
      std::size_t v = it == counts.end() ? 0 : it->second;
      column_total[k] += v;
      tsv << "\t" << v;
    }
    tsv << "\n";
  }
  tsv << "total\t" << all;
  for (const auto& k : cols) tsv << "\t" << column_total[k];
  tsv << "\n";
  WriteFile(findings / ("summary-s" + std::to_string(seed) + ".tsv"), tsv.str());
  // aligned on the terminal
  std::vector<std::vector<std::string>> rows;
  for (const auto& line : SplitLines(tsv.str())) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) f.push_back(cell);
    rows.push_back(f);
  }
  std::vector<std::size_t> width(rows[0].size(), 0);
  for (const auto& row : rows)
    for (std::size_t k = 0; k < row.size(); ++k) width[k] = std::max(width[k], row[k].size());
  for (const auto& row : rows) {
    for (std::size_t k = 0; k < row.size(); ++k) {
      std::string cell = row[k];
      if (k == 0) cell += std::string(width[k] - cell.size(), ' ');
      else cell = std::string(width[k] - cell.size(), ' ') + cell;
      std::cout << cell << (k + 1 < row.size() ? "  " : "\n");
    }
  }
  double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - campaign_start).count();
  std::cout << all << " cases (seed " << seed << "), " << total_findings << " findings, " << s << " s; findings in "
            << findings.string() << "\n";
  return total_findings == 0 ? 0 : 1;
}
