#pragma once
// Helpers of the CSV log tests: a parse error of text read as "sample.csv", options without the
// time checks, and a double's bits for bit-exact comparisons.

#include <bit>
#include <cstdint>
#include <string>

#include "core/csv_log.h"
#include "tests/test_support.h"

namespace mfdc::test {

inline std::string ParseError(const std::string& text, const CsvReadOptions& options = {}) {
  return CsvParseError(text, "sample.csv", options);
}

inline CsvReadOptions NoTime() {
  CsvReadOptions options;
  options.require_time = false;
  return options;
}

inline std::uint64_t Bits(double x) { return std::bit_cast<std::uint64_t>(x); }

}  // namespace mfdc::test
