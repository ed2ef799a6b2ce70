#pragma once
// One {value, name} table per enum. Its parse, its print and the "expected one of" list of its
// refusal all read the table, so a new value is one line and the three cannot disagree.
//
// A header that defines an enum names it next to the definition:
//
//   template <> struct EnumNames<InputHold> {
//     static constexpr EnumName<InputHold> kTable[] = {{InputHold::kZeroOrderHold, "zoh"}, ...};
//   };
//
// and every user then writes NameOf(value), ParseEnum<InputHold>(text, "--input-hold") or
// EnumChoices<InputHold>().

#include <cassert>
#include <optional>
#include <string>
#include <string_view>

#include <fmt/format.h>

#include "core/echo.h"
#include "core/error.h"

namespace mfdc {

template <typename Enum>
struct EnumName {
  Enum value;
  std::string_view name;
};

/// Specialized next to each named enum with `static constexpr EnumName<Enum> kTable[]`.
template <typename Enum>
struct EnumNames;

template <typename Enum>
concept NamedEnum = requires { EnumNames<Enum>::kTable; };

/// The name of `value` in its table. A value the table leaves out (one never printed or parsed,
/// such as GainDesignMethod::kGiven) is a programmer error.
template <NamedEnum Enum>
constexpr std::string_view NameOf(Enum value) {
  for (const auto& entry : EnumNames<Enum>::kTable) {
    if (entry.value == value) return entry.name;
  }
  assert(false && "an enum value missing from its EnumNames table");
  return "?";
}

/// The value named `name` exactly, if the table has it.
template <NamedEnum Enum>
constexpr std::optional<Enum> FindEnum(std::string_view name) {
  for (const auto& entry : EnumNames<Enum>::kTable) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

/// The table's names as a list for a message: "a", "a or b", "one of a, b or c".
template <NamedEnum Enum>
std::string EnumChoices() {
  const auto& table = EnumNames<Enum>::kTable;
  const std::size_t n = std::size(table);
  std::string list = n > 2 ? "one of " : "";
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) list += i + 1 == n ? " or " : ", ";
    list += table[i].name;
  }
  return list;
}

/// The value named `name`; otherwise throws InputError "WHAT NAME: expected a or b" (EnumChoices), with
/// `what` the option or field being read (as the caller knows it) and the name escaped and cut.
template <NamedEnum Enum>
Enum ParseEnum(std::string_view name, std::string_view what) {
  if (const auto value = FindEnum<Enum>(name)) return *value;
  throw InputError(fmt::format("{} {}: expected {}", what, Echo(name, 40), EnumChoices<Enum>()));
}

}  // namespace mfdc
