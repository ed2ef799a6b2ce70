#pragma once
// Figures through gnuplot: the data go to a temporary file, a script draws them into a PNG and an
// SVG of the same name, each renamed into place only when gnuplot succeeds.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mfdc::cli {

struct PlotSeries {
  int column;         // column of the data matrix (1-based for gnuplot's `using`, after the x column 1)
  std::string title;  // drawn literally (no gnuplot markup: an underscore stays an underscore)
  std::string style;  // e.g. "lines lw 2 lc rgb '#1f77b4'"
};

/// A labelled line across a panel: vertical at x = at, or horizontal at y = at.
struct PlotMarker {
  double at = 0;
  std::string label;
};

struct PlotPanel {
  std::string ylabel;
  std::string title;
  std::vector<PlotSeries> series;
  bool log_y = false;                     // logarithmic y axis (for error panels)
  std::vector<PlotMarker> x_markers;      // e.g. the end of the training data
  std::vector<PlotMarker> y_markers;      // e.g. a tracking reference
};

/// Draws panels in a rows x cols grid (row-major order) from `data` (samples x columns, column 0
/// the x axis) into `png` and into the SVG beside it (`png` with its extension replaced by .svg).
/// Legends sit outside the plot area so they cover no data. Throws InputError when gnuplot is
/// missing or fails; neither file is then written.
void PlotPanels(const std::string& png, const Eigen::Ref<const Eigen::MatrixXd>& data, const std::vector<PlotPanel>& panels,
                int rows, int cols, const std::string& xlabel, const std::string& title, int width = 1400,
                int height = 900);

/// The SVG written beside `png` by PlotPanels.
std::string SvgBeside(const std::string& png);

}  // namespace mfdc::cli
