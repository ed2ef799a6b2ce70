// One identification through mfdc's C++ API: identify_one LOG.csv T_END prints the learned
// equations of the log's first T_END seconds.
#include <cstdlib>
#include <iostream>

#include "core/csv_log.h"
#include "solvers/sindy.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: identify_one LOG.csv T_END\n";
    return 2;
  }
  const mfdc::Log log = mfdc::ReadCsvLog(argv[1]);
  const mfdc::IdentificationData data = mfdc::SelectIdentificationData(log, {}, {}, true, std::atof(argv[2]));
  mfdc::IdentifyOptions options;
  options.library = "paper";
  options.sg_window = 0;  // window and order by generalized cross-validation
  mfdc::SparseModel model;
  mfdc::IdentifySummary summary;
  if (!mfdc::Identify(options, data, &model, &summary)) {
    std::cerr << summary.message << "\n";
    return 1;
  }
  std::cout << model.Equations(3);
  return 0;
}
