#pragma once
// JSON from outside (models, scenarios, network.json): parsed with the nesting depth bounded and
// duplicate keys refused, and read field by field with messages of one form,
// "file: path.to.field: expected ..., found ..." (docs/input-rules.md). No text of the JSON
// library reaches a message.

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace mfdc {

/// Deepest nesting of arrays and objects accepted (a model or scenario needs about 4 levels).
inline constexpr int kMaxJsonDepth = 100;

/// Parses `text`, read from `source`. Throws InputError naming source:line:column for malformed
/// JSON and nesting deeper than kMaxJsonDepth (checked before parsing), and source: path for a
/// key given twice in one object.
nlohmann::json ParseJson(std::string_view text, const std::string& source);
/// ParseJson of a whole file.
nlohmann::json ReadJsonFile(const std::string& path);

/// A value as "found ..." shows it: scalars as written (escaped and cut, core/echo.h), lists and
/// objects by their size.
std::string Found(const nlohmann::json& value);

/// Typed reads of one value; `where` names it ("file: path.to.field") in the InputError thrown
/// when the value has another type or lies outside the range.
double FiniteNumber(const nlohmann::json& value, const std::string& where);
/// An integer in [lo, hi]; a number with a fraction (1.5) or written as a float (1e3) is refused.
long long Integer(const nlohmann::json& value, const std::string& where, long long lo, long long hi);
std::string String(const nlohmann::json& value, const std::string& where);
/// A list of strings, at most max_items of them.
std::vector<std::string> StringList(const nlohmann::json& value, const std::string& where, std::size_t max_items);

/// The path of member `key` of the value at `where`: "file: a.b" gives "file: a.b.key", the top
/// level "file:" gives "file: key".
std::string Member(const std::string& where, std::string_view key);
/// FiniteNumber of object[key], or `fallback` when the object has no such key.
double NumberOr(const nlohmann::json& object, const char* key, double fallback, const std::string& where);
/// Refuses a value that is not an object.
void RequireObject(const nlohmann::json& value, const std::string& where);

}  // namespace mfdc
