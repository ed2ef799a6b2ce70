#pragma once
// Figures through gnuplot: the data go to a temporary file, a script draws them into a PNG that
// is renamed into place only when gnuplot succeeds.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mfdc::cli {

struct PlotSeries {
  int column;         // column of the data matrix (1-based for gnuplot's `using`, after the x column 1)
  std::string title;
  std::string style;  // e.g. "lines lw 2 lc rgb '#1f77b4'"
};

struct PlotPanel {
  std::string ylabel;
  std::string title;
  std::vector<PlotSeries> series;
};

/// Draws panels in a rows x cols grid (row-major order) from `data` (samples x columns, column 0
/// the x axis) into `png`. Throws InputError when gnuplot is missing or fails.
void PlotPanels(const std::string& png, const Eigen::Ref<const Eigen::MatrixXd>& data, const std::vector<PlotPanel>& panels,
                int rows, int cols, const std::string& xlabel, const std::string& title, int width = 1400,
                int height = 900);

}  // namespace mfdc::cli
