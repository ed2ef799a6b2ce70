#include "cli/gnuplot.h"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace mfdc::cli {

namespace {
std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}
}  // namespace

void PlotPanels(const std::string& png, const Eigen::Ref<const Eigen::MatrixXd>& data, const std::vector<PlotPanel>& panels,
                int rows, int cols, const std::string& xlabel, const std::string& title, int width, int height) {
  namespace fs = std::filesystem;
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
    throw InputError(fmt::format("{}: gnuplot is not installed (apt-get install gnuplot-nox)", png));
  }
  const fs::path target(png);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  const std::string stem = fmt::format("{}.tmp.{}", png, static_cast<long>(::getpid()));
  const std::string dat = stem + ".dat", script = stem + ".gp", image = stem + ".png";
  {
    std::ofstream out(dat);
    std::string line;
    for (Eigen::Index i = 0; i < data.rows(); ++i) {
      line.clear();
      for (Eigen::Index c = 0; c < data.cols(); ++c) line += fmt::format("{}{:.9g}", c ? " " : "", data(i, c));
      line += '\n';
      out << line;
    }
  }
  {
    std::ofstream gp(script);
    gp << fmt::format("set terminal pngcairo size {},{} enhanced font 'Sans,10'\n", width, height);
    gp << fmt::format("set output {}\n", Quote(image));
    gp << fmt::format("set multiplot layout {},{} title {}\n", rows, cols, Quote(title));
    gp << "set grid\nset key top right font ',8'\n";
    for (const auto& panel : panels) {
      gp << fmt::format("set title {}\nset xlabel {}\nset ylabel {}\n", Quote(panel.title), Quote(xlabel), Quote(panel.ylabel));
      std::string plot = "plot ";
      for (size_t s = 0; s < panel.series.size(); ++s) {
        const auto& ser = panel.series[s];
        plot += fmt::format("{}{} using 1:{} with {} title {}", s ? ", " : "", Quote(dat), ser.column + 1, ser.style,
                            Quote(ser.title));
      }
      gp << plot << "\n";
    }
    gp << "unset multiplot\n";
  }
  const int rc = std::system(fmt::format("gnuplot {} 2>{}.err", Quote(script), stem).c_str());
  std::error_code ec;
  if (rc != 0 || !fs::exists(image)) {
    fs::remove(dat, ec);
    fs::remove(script, ec);
    fs::remove(image, ec);
    fs::remove(stem + ".err", ec);
    throw InputError(fmt::format("{}: gnuplot failed (exit {})", png, rc));
  }
  fs::rename(image, target);
  fs::remove(dat, ec);
  fs::remove(script, ec);
  fs::remove(stem + ".err", ec);
}

}  // namespace mfdc::cli
