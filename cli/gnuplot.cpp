#include "cli/gnuplot.h"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/echo.h"
#include "core/error.h"

namespace mfdc::cli {

namespace {
// A gnuplot single-quoted string (' doubled).
std::string QuotePath(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}
// Text drawn on a figure: non-printable bytes escaped and long text cut (Echo), then quoted.
std::string Quote(const std::string& s) { return QuotePath(Echo(s, 120)); }
// A POSIX shell single-quoted word.
std::string QuoteShell(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// The multiplot for one terminal: panels, their markers and series.
std::string DrawCommands(const std::string& dat, const std::vector<PlotPanel>& panels, int rows, int cols,
                         const std::string& xlabel, const std::string& title) {
  std::string gp = fmt::format("set multiplot layout {},{} title {}\n", rows, cols, Quote(title));
  gp += "set grid\nset key outside right top font ',8'\n";
  for (const auto& panel : panels) {
    gp += fmt::format("set title {}\nset xlabel {}\nset ylabel {}\nunset arrow\nunset label\n", Quote(panel.title),
                      Quote(xlabel), Quote(panel.ylabel));
    gp += panel.log_y ? "set logscale y\nset format y '%.0e'\n" : "unset logscale y\nset format y '% h'\n";
    for (const auto& m : panel.x_markers) {
      gp += fmt::format("set arrow from first {0:.17g}, graph 0 to first {0:.17g}, graph 1 nohead dt 2 lc rgb '#555555'\n"
                        "set label {1} at first {0:.17g}, graph 0.93 offset 0.5,0 font ',8'\n",
                        m.at, Quote(m.label));
    }
    for (const auto& m : panel.y_markers) {
      gp += fmt::format("set arrow from graph 0, first {0:.17g} to graph 1, first {0:.17g} nohead dt 3 lc rgb '#555555'\n"
                        "set label {1} at graph 0.01, first {0:.17g} offset 0,0.7 font ',8'\n",
                        m.at, Quote(m.label));
    }
    std::string plot = "plot ";
    for (size_t s = 0; s < panel.series.size(); ++s) {
      const auto& ser = panel.series[s];
      plot += fmt::format("{}{} using 1:{} with {} title {}", s ? ", " : "", QuotePath(dat), ser.column + 1, ser.style,
                          Quote(ser.title));
    }
    gp += plot + "\n";
  }
  return gp + "unset multiplot\n";
}
}  // namespace

std::string SvgBeside(const std::string& png) { return std::filesystem::path(png).replace_extension(".svg").string(); }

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
  const std::string svg = stem + ".svg";
  {
    std::ofstream gp(script);
    const std::string draw = DrawCommands(dat, panels, rows, cols, xlabel, title);
    gp << fmt::format("set terminal pngcairo size {},{} noenhanced font 'Sans,10'\nset output {}\n", width, height, QuotePath(image))
       << draw;
    gp << fmt::format("set terminal svg size {},{} noenhanced font 'Sans,10' background '#ffffff'\nset output {}\n", width,
                      height, QuotePath(svg))
       << draw << "set output\n";
  }
  const int rc = std::system(fmt::format("gnuplot {} 2>{}", QuoteShell(script), QuoteShell(stem + ".err")).c_str());
  std::error_code ec;
  const bool drawn = rc == 0 && fs::exists(image) && fs::exists(svg);
  if (drawn) {
    fs::rename(image, target);
    fs::rename(svg, SvgBeside(png));
  }
  fs::remove(image, ec);
  fs::remove(svg, ec);
  fs::remove(dat, ec);
  fs::remove(script, ec);
  fs::remove(stem + ".err", ec);
  if (!drawn) throw InputError(fmt::format("{}: gnuplot failed (exit {})", Echo(png, kMaxMessageBytes), rc));
}

}  // namespace mfdc::cli
