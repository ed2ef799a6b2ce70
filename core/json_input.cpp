#include "core/json_input.h"

#include <fmt/format.h>

#include <cmath>
#include <set>

#include "core/atomic_file.h"
#include "core/echo.h"
#include "core/error.h"

namespace mfdc {

namespace {

struct Position {
  std::size_t line = 1, column = 1;
};

Position PositionOf(std::string_view text, std::size_t byte) {
  Position p;
  for (std::size_t i = 0; i < std::min(byte, text.size()); ++i) {
    if (text[i] == '\n') {
      ++p.line;
      p.column = 1;
    } else {
      ++p.column;
    }
  }
  return p;
}

// The nesting depth, before the parser sees the text: strings are skipped, brackets counted.
void CheckDepth(std::string_view text, const std::string& source) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) {
        const Position p = PositionOf(text, i);
        throw InputError(fmt::format("{}:{}:{}: expected JSON nested at most {} levels deep, found more", source, p.line,
                                     p.column, kMaxJsonDepth));
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

// The open arrays and objects while parsing, to find a key given twice and name its path.
struct Frame {
  bool object = false;
  std::set<std::string> keys;
  std::string key;
  std::size_t index = 0;
};

std::string PathOf(const std::vector<Frame>& frames) {
  std::string path;
  for (const Frame& f : frames) {
    if (f.object) {
      if (!path.empty()) path += '.';
      path += Echo(f.key);
    } else {
      path += fmt::format("[{}]", f.index);
    }
  }
  return path;
}

// "[json.exception.parse_error.101] parse error at line 1, column 2: syntax error ..." -> "syntax error ...".
std::string LibraryReason(const std::string& what) {
  std::string reason = what;
  if (const auto close = reason.find("] "); reason.rfind("[json.exception", 0) == 0 && close != std::string::npos) {
    reason = reason.substr(close + 2);
  }
  if (const auto column = reason.find(", column "); column != std::string::npos) {
    if (const auto colon = reason.find(": ", column); colon != std::string::npos) reason = reason.substr(colon + 2);
  }
  return Echo(reason, 120);
}

}  // namespace

nlohmann::json ParseJson(std::string_view text, const std::string& source) {
  CheckDepth(text, source);
  std::vector<Frame> frames;
  using Event = nlohmann::json::parse_event_t;
  const nlohmann::json::parser_callback_t track = [&](int, Event event, nlohmann::json& parsed) {
    switch (event) {
      case Event::object_start:
      case Event::array_start:
        frames.push_back(Frame{event == Event::object_start, {}, {}, 0});
        break;
      case Event::key:
        frames.back().key = parsed.get<std::string>();
        if (!frames.back().keys.insert(frames.back().key).second) {
          throw InputError(fmt::format("{}: {}: expected each key once in an object, found it twice", source, PathOf(frames)));
        }
        break;
      case Event::object_end:
      case Event::array_end:
        frames.pop_back();
        if (!frames.empty() && !frames.back().object) ++frames.back().index;
        break;
      case Event::value:
        if (!frames.empty() && !frames.back().object) ++frames.back().index;
        break;
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text.begin(), text.end(), track);
  } catch (const nlohmann::json::parse_error& e) {
    const Position p = PositionOf(text, e.byte == 0 ? 0 : e.byte - 1);
    throw InputError(fmt::format("{}:{}:{}: not valid JSON: {}", source, p.line, p.column, LibraryReason(e.what())));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON: {}", source, LibraryReason(e.what())));
  }
}

nlohmann::json ReadJsonFile(const std::string& path) { return ParseJson(ReadWholeFile(path), path); }

std::string Found(const nlohmann::json& value) {
  if (value.is_array()) return fmt::format("a list of {} items", value.size());
  if (value.is_object()) return fmt::format("an object with {} keys", value.size());
  return Echo(value.dump());
}

double FiniteNumber(const nlohmann::json& value, const std::string& where) {
  if (!value.is_number() || !std::isfinite(value.get<double>())) {
    throw InputError(fmt::format("{}: expected a finite number, found {}", where, Found(value)));
  }
  return value.get<double>();
}

long long Integer(const nlohmann::json& value, const std::string& where, long long lo, long long hi) {
  bool ok = false;
  long long v = 0;
  if (value.is_number_unsigned()) {
    const auto u = value.get<std::uint64_t>();
    ok = u <= static_cast<std::uint64_t>(hi);
    v = static_cast<long long>(u);
  } else if (value.is_number_integer()) {
    v = value.get<long long>();
    ok = true;
  }
  if (!ok || v < lo || v > hi) {
    throw InputError(fmt::format("{}: expected an integer in {}..{}, found {}", where, lo, hi, Found(value)));
  }
  return v;
}

std::string String(const nlohmann::json& value, const std::string& where) {
  if (!value.is_string()) throw InputError(fmt::format("{}: expected a string, found {}", where, Found(value)));
  return value.get<std::string>();
}

std::vector<std::string> StringList(const nlohmann::json& value, const std::string& where, std::size_t max_items) {
  if (!value.is_array() || value.size() > max_items) {
    throw InputError(fmt::format("{}: expected a list of at most {} strings, found {}", where, max_items, Found(value)));
  }
  std::vector<std::string> out;
  out.reserve(value.size());
  for (std::size_t i = 0; i < value.size(); ++i) out.push_back(String(value[i], fmt::format("{}[{}]", where, i)));
  return out;
}

std::string Member(const std::string& where, std::string_view key) {
  return !where.empty() && where.back() == ':' ? fmt::format("{} {}", where, key) : fmt::format("{}.{}", where, key);
}

double NumberOr(const nlohmann::json& object, const char* key, double fallback, const std::string& where) {
  return object.contains(key) ? FiniteNumber(object[key], Member(where, key)) : fallback;
}

void RequireObject(const nlohmann::json& value, const std::string& where) {
  if (!value.is_object()) throw InputError(fmt::format("{}: expected an object, found {}", where, Found(value)));
}

}  // namespace mfdc
