// libFuzzer target: the CSV log readers, in memory (ParseCsvLog) and in blocks (CsvBlockReader,
// with 64-byte blocks so that rows straddle block ends).
#include <cstdio>
#include <string>

#include "core/csv_block_reader.h"
#include "core/csv_log.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, std::size_t size) {
  using namespace mfdc;
  const std::string_view text = fuzz::AsText(data, size);
  fuzz::Refusable("log.csv", text, [&] { ParseCsvLog(text, "log.csv"); });
  fuzz::Refusable("log.csv", text, [&] {
    CsvReadOptions irregular;  // jitter and gaps accepted, as identify reads logs
    irregular.irregular_time = true;
    ParseCsvLog(text, "log.csv", irregular);
  });
  const std::string& path = fuzz::WriteScratchFile(text);
  if (path.empty()) return 0;
  fuzz::Refusable(path.c_str(), text, [&] {
    CsvBlockReader reader(path, {}, 64);
    Eigen::MatrixXd block;
    while (reader.Next(&block)) {
    }
  });
  return 0;
}
