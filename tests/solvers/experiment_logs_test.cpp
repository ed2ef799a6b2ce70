// Real loggers' logs: jittered and gapped time stamps and several experiments of one agent give
// the model of the uniform log, on the paper's agent sampled from a fine simulation.
#include "solvers/experiment_logs.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/scenario.h"
#include "solvers/sindy.h"
#include "tests/test_support.h"

namespace mfdc {
namespace {

// The paper's agent 0 simulated every 5e-5 s up to 20 s: logs are taken from its samples, so
// every logged value is the true state at its logged time.
struct FineLog {
  Eigen::MatrixXd values;  // t, states, inputs
  std::vector<std::string> names;
  AgentDynamics truth;
};

const FineLog& Fine() {
  static const FineLog fine = [] {
    const Scenario sc = Scenario::Load(std::string(MFDC_DATA_DIR) + "/paper/scenario.json");
    FineLog f;
    f.values = SimulateAgent(sc, 0, std::llround(20.0 / sc.sample_time) + 1);
    f.names = AgentLogColumns(sc.agents[0]);
    f.truth = sc.agents[0].dynamics;
    return f;
  }();
  return fine;
}

// A CSV log of the fine rows `rows`, in order, with 17 significant digits.
std::string LogText(const std::vector<Eigen::Index>& rows) {
  const FineLog& f = Fine();
  std::string text = fmt::format("{}\n", fmt::join(f.names, ","));
  for (const Eigen::Index r : rows) {
    for (Eigen::Index c = 0; c < f.values.cols(); ++c) text += fmt::format("{}{:.17g}", c ? "," : "", f.values(r, c));
    text += '\n';
  }
  return text;
}

constexpr Eigen::Index kStride = 200;  // h = 200 * 5e-5 = 0.01 s

// Fine rows of a log sampled every 0.01 s over [t0, t1), each time moved by up to `jitter` fine
// samples (a jitter of 40 is +-0.002 s, so steps stay within 0.006 .. 0.014 s).
std::vector<Eigen::Index> Rows(double t0, double t1, int jitter = 0, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> shift(-jitter, jitter);
  std::vector<Eigen::Index> rows;
  for (Eigen::Index k = std::llround(t0 / 0.01); k < std::llround(t1 / 0.01); ++k) {
    const Eigen::Index base = k * kStride;
    // The input switches every 0.5 s; those samples keep their time, as a controller logs the
    // tick at which it applies a new input.
    const Eigen::Index r = k % 50 == 0 ? base : base + shift(rng);
    if (r >= 0 && r < Fine().values.rows()) rows.push_back(r);
  }
  return rows;
}

Log Parse(const std::string& text, const std::string& name) {
  CsvReadOptions csv;
  csv.irregular_time = true;
  return ParseCsvLog(text, name, csv);
}

struct Fit {
  SparseModel model;
  IdentifySummary summary;
  ExperimentData experiments;
};

Fit IdentifyLogs(const std::vector<Log>& logs) {
  Fit fit;
  fit.experiments = GatherExperimentLogs(logs, {}, {});
  IdentifyOptions o;  // window 11, order 3
  EXPECT_TRUE(Identify(o, fit.experiments.data, &fit.model, &fit.summary)) << fit.summary.message;
  return fit;
}

// Largest |a - b| over the coefficients, and whether the sparsity patterns agree.
double Difference(const SparseModel& a, const SparseModel& b) {
  EXPECT_TRUE(((a.coefficients().array() != 0) == (b.coefficients().array() != 0)).all()) << a.Equations() << b.Equations();
  return (a.coefficients() - b.coefficients()).cwiseAbs().maxCoeff();
}

double ErrorToTruth(const SparseModel& model) {
  const auto t = Fine().truth.TrueCoefficients(model.states(), model.inputs());
  double worst = 0;
  for (const auto& eq : model.states())
    for (const auto& term : model.library().Names())
      worst = std::max(worst, std::abs(t[eq].value(term, 0.0) - model.Coefficient(eq, term)));
  return worst;
}

const Fit& Uniform() {
  static const Fit fit = IdentifyLogs({Parse(LogText(Rows(0, 20)), "uniform.csv")});
  return fit;
}

TEST(ExperimentLogs, UniformLogIsUsedAsLogged) {
  const Fit& u = Uniform();
  EXPECT_EQ(u.experiments.resampled_stretches, 0);
  EXPECT_EQ(u.experiments.gaps, 0);
  EXPECT_TRUE(u.experiments.data.stretch_starts.empty());
  EXPECT_EQ(u.summary.samples, 2000);
  // The central difference's bias, |x'''| h^2 / 6 = omega^2 h^2 / 6 |xdot|, is about 1e-4 relative here.
  EXPECT_LT(ErrorToTruth(u.model), 1e-3) << u.model.Equations();
}

// Jitter of +-20 % of the step: the cubic through the 4 nearest samples errs by about
// |x''''| h^4 / 24 ~ 1e-9 here (|x''''| ~ 1 for the paper's oscillator at h = 0.01), and the
// central difference turns that into ~1e-7 on xdot; the coefficients then move by the same
// order, far below the uniform log's own error to the truth (the filter's bias, ~1e-5).
TEST(ExperimentLogs, JitteredTimeGivesTheModelOfTheUniformLog) {
  const Log log = Parse(LogText(Rows(0, 20, 40)), "jittered.csv");
  EXPECT_FALSE(log.uniform);
  EXPECT_GT(log.max_step_deviation, 0.15);
  EXPECT_TRUE(log.gaps.empty());
  const Fit j = IdentifyLogs({log});
  EXPECT_EQ(j.experiments.resampled_stretches, 1);
  EXPECT_NEAR(j.experiments.data.h, 0.01, 2e-6);  // the mean step (the last time is jittered)
  const double difference = Difference(j.model, Uniform().model);
  RecordProperty("jitter_difference", fmt::format("{:.3g}", difference));
  EXPECT_LT(difference, 1e-5) << j.model.Equations();
  EXPECT_LT(ErrorToTruth(j.model), 1e-3) << j.model.Equations();
}

// A 0.3 s hole (30 dropped samples) is a gap: two stretches, each its own segments, so only
// the rows of the hole and the windows' edges are lost, and the model is the uniform one.
TEST(ExperimentLogs, GapIsASegmentBreak) {
  std::vector<Eigen::Index> rows = Rows(0, 7.2);
  const std::vector<Eigen::Index> rest = Rows(7.5, 20);
  rows.insert(rows.end(), rest.begin(), rest.end());
  const Log log = Parse(LogText(rows), "gapped.csv");
  ASSERT_EQ(log.gaps.size(), 1u);
  EXPECT_EQ(log.gaps[0], 720);
  const Fit g = IdentifyLogs({log});
  EXPECT_EQ(g.experiments.gaps, 1);
  EXPECT_EQ(g.experiments.resampled_stretches, 0);
  ASSERT_EQ(g.experiments.data.stretch_starts.size(), 1u);
  EXPECT_EQ(g.experiments.data.stretch_starts[0], 720);
  EXPECT_LT(Difference(g.model, Uniform().model), 1e-6) << g.model.Equations();
}

// Without the break the smoothing windows and differences would straddle the hole: far worse.
TEST(ExperimentLogs, IgnoringTheGapWouldBiasTheFit) {
  std::vector<Eigen::Index> rows = Rows(0, 7.2);
  const std::vector<Eigen::Index> rest = Rows(7.5, 20);
  rows.insert(rows.end(), rest.begin(), rest.end());
  const Log log = Parse(LogText(rows), "gapped.csv");
  ExperimentData e = GatherExperimentLogs({log}, {}, {});
  e.data.stretch_starts.clear();
  SparseModel model;
  IdentifySummary summary;
  ASSERT_TRUE(Identify(IdentifyOptions{}, e.data, &model, &summary));
  EXPECT_GT(ErrorToTruth(model), 10 * ErrorToTruth(Uniform().model));
}

// Three experiments of 0 .. 7, 7 .. 14 and 14 .. 20 s fitted as one model: the rows of one long
// log but the few next to the cuts, so the same model to within the filter's edge effects.
TEST(ExperimentLogs, SeveralExperimentsGiveTheModelOfOneLongLog) {
  const Fit s = IdentifyLogs({Parse(LogText(Rows(0, 7)), "a.csv"), Parse(LogText(Rows(7, 14)), "b.csv"),
                              Parse(LogText(Rows(14, 20)), "c.csv")});
  EXPECT_EQ(s.experiments.logs, 3);
  EXPECT_EQ(s.experiments.data.stretch_starts, (std::vector<Eigen::Index>{700, 1400}));
  EXPECT_EQ(s.summary.samples, 2000);
  EXPECT_LT(Difference(s.model, Uniform().model), 1e-6) << s.model.Equations();
  // The weak form, windows inside each experiment, agrees too.
  IdentifyOptions weak;
  weak.formulation = Formulation::kWeak;
  SparseModel a, b;
  IdentifySummary sa, sb;
  ASSERT_TRUE(Identify(weak, s.experiments.data, &a, &sa)) << sa.message;
  ASSERT_TRUE(Identify(weak, Uniform().experiments.data, &b, &sb)) << sb.message;
  EXPECT_LT(sa.weak.windows, sb.weak.windows);  // none across the cuts
  EXPECT_LT(ErrorToTruth(a), 1e-3) << a.Equations();
}

TEST(ExperimentLogs, LogsWithDifferentColumnsAreRefusedNamingFileAndColumn) {
  const Log a = Parse(LogText(Rows(0, 1)), "a.csv");
  const std::string other = "t,x1,x9,u\n0,1,2,3\n0.01,1,2,3\n0.02,1,2,3\n";
  try {
    GatherExperimentLogs({a, Parse(other, "b.csv")}, {}, {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("b.csv: no column 'x2', which a.csv has"), std::string::npos) << e.what();
  }
  const std::string slow = "t,x1,x2,u\n0,1,2,3\n0.05,1,2,3\n0.1,1,2,3\n";
  try {
    GatherExperimentLogs({a, Parse(slow, "slow.csv")}, {}, {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("slow.csv: sample time 0.05 s, but a.csv has 0.01 s"), std::string::npos)
        << e.what();
  }
  const std::string units = "t,x1 [m],x2,u\n0,1,2,3\n0.01,1,2,3\n0.02,1,2,3\n";
  try {
    GatherExperimentLogs({a, Parse(units, "units.csv")}, {}, {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("units.csv: column 'x1' is in [m]"), std::string::npos) << e.what();
  }
}

// The resampling is exact for a cubic and for a held input, each run between switches on its
// own grid starting at the switch.
TEST(ExperimentLogs, ResampleIsExactForCubicsAndHeldInputs) {
  const Eigen::VectorXd t = (Eigen::VectorXd(8) << 0, 0.9, 2.1, 2.9, 4.2, 5.0, 5.8, 7.1).finished();
  Eigen::MatrixXd X(8, 1), U(8, 1);
  for (int i = 0; i < 8; ++i) {
    X(i, 0) = 1 - 2 * t[i] + 0.5 * t[i] * t[i] * t[i];
    U(i, 0) = t[i] < 4 ? 1.0 : -3.0;  // switches at sample 4 (t = 4.2)
  }
  std::vector<Eigen::MatrixXd> Xr, Ur;
  ResampleStretch(t, X, U, {4}, 1.0, &Xr, &Ur);
  // Run 0 on 0, 1, 2, 3, 4 (before the switch at 4.2); run 1 on 4.2, 5.2, 6.2 (up to 7.1).
  ASSERT_EQ(Xr.size(), 2u);
  ASSERT_EQ(Xr[0].rows(), 5);
  ASSERT_EQ(Xr[1].rows(), 3);
  for (int r = 0; r < 2; ++r) {
    for (Eigen::Index i = 0; i < Xr[r].rows(); ++i) {
      const double tau = (r == 0 ? 0.0 : 4.2) + static_cast<double>(i);
      EXPECT_NEAR(Xr[r](i, 0), 1 - 2 * tau + 0.5 * tau * tau * tau, 1e-12) << r << " " << i;
      EXPECT_NEAR(Ur[r](i, 0), r == 0 ? 1.0 : -3.0, 1e-12) << r << " " << i;
    }
  }
}

}  // namespace
}  // namespace mfdc
