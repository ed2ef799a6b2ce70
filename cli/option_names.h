#pragma once
// The command line's names for the library's option fields. Messages from the layers name a field
// as `Struct::field` ("StlsqOptions::threshold = -1: expected a finite number >= 0"), as Ceres's
// option checks do, since a library caller sets fields, not flags. What the command line prints
// names the flag that sets the field instead ("--threshold -1: expected a finite number >= 0").
// The table in cli/option_names.cpp is the one place that knows both names.

#include <string>
#include <string_view>

namespace mfdc::cli {

/// `message` with every `Struct::field` of the table written as its flag: "Struct::field = v"
/// becomes "--flag v", any other mention "--flag". A field name counts only as a whole word, so
/// StlsqOptions::threshold_path is not StlsqOptions::threshold. Text without such names comes
/// back unchanged, so translating twice is harmless.
std::string InCommandLineTerms(std::string_view message);

}  // namespace mfdc::cli
