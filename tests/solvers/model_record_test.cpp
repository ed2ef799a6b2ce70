#include "solvers/model_record.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <vector>

#include "core/candidate_library.h"

namespace mfdc {
namespace {

// dx1/dt = -0.5 x1 + 2 x2 + u, dx2/dt = -x1 on the library poly:1 with the input.
SparseModel TwoStateModel() {
  const CandidateLibrary library = CandidateLibrary::FromSpec("poly:1,input", {"x1", "x2"}, {"u"});
  Eigen::MatrixXd gamma = Eigen::MatrixXd::Zero(library.size(), 2);
  gamma(library.IndexOf("x1"), 0) = -0.5;
  gamma(library.IndexOf("x2"), 0) = 2;
  gamma(library.IndexOf("u"), 0) = 1;
  gamma(library.IndexOf("x1"), 1) = -1;
  return SparseModel(SparseModel::Kind::kDynamics, library, {"u"}, gamma);
}

TEST(RecordIdentification, WritesWhatTheSummarySaysUnderTheResolvedOptions) {
  SparseModel model = TwoStateModel();
  const CandidateLibrary& library = model.library();
  IdentifyOptions options;
  options.stlsq.threshold_path = 24;
  IdentifySummary summary;
  summary.status = IdentifySummary::Status::kIdentified;
  summary.samples = 1000;
  summary.rows_used = 990;
  summary.sample_time = 0.01;
  summary.segments = 3;
  summary.stlsq.status = StlsqSummary::Status::kMaxSweeps;
  summary.stlsq.sweeps = 10;
  summary.stlsq.threshold = Eigen::Vector2d(0.03, 0.07);
  summary.stlsq.path_length = 24;
  summary.residual_rms = Eigen::Vector2d(1e-3, 2e-3);
  summary.full_residual_rms = Eigen::Vector2d(9e-4, 2e-3);
  summary.standard_errors = Eigen::MatrixXd::Constant(library.size(), 2, 0.25);
  summary.standard_errors_kind = "block-jackknife";
  summary.warnings = {"input 'u' enters one equation"};
  summary.sg_window = 21;
  summary.sg_order = 3;
  summary.units = {{"x1", "m"}, {"u", "N"}};
  RecordIdentification(options, summary, &model);

  const nlohmann::json& fit = model.fit;
  EXPECT_EQ(fit["status"], "max-sweeps");
  EXPECT_EQ(fit["samples"], 1000);
  EXPECT_EQ(fit["rows"], 990);
  EXPECT_EQ(fit["sample_time"], 0.01);
  EXPECT_EQ(fit["segments"], 3);
  EXPECT_EQ(fit["threshold"], (std::vector<double>{0.03, 0.07}));
  EXPECT_EQ(fit["warnings"], (std::vector<std::string>{"input 'u' enters one equation"}));
  // Standard errors of the active terms only, per equation.
  EXPECT_EQ(fit["standard_errors"]["x1"].size(), 3u);
  EXPECT_EQ(fit["standard_errors"]["x2"].size(), 1u);
  EXPECT_EQ(fit["standard_errors"]["x2"]["x1"], 0.25);
  EXPECT_EQ(fit["standard_errors_kind"], "block-jackknife");
  EXPECT_FALSE(fit.contains("refinement"));
  const nlohmann::json& o = model.options;
  EXPECT_EQ(o["threshold"], "auto");
  EXPECT_EQ(o["sg_window"], 21);
  EXPECT_EQ(o["sg_automatic"], false);
  EXPECT_FALSE(o.contains("sg_selection"));
  EXPECT_FALSE(o.contains("input_hold"));  // the strong form does not integrate the inputs
  EXPECT_EQ(o["units"]["x1"], "m");
  EXPECT_EQ(o["units"]["u"], "N");
  EXPECT_EQ(o["target"], "dynamics");

  // The weak form and a refinement that kept its start: the record says how the inputs were
  // taken and which errors the model holds.
  options.formulation = Formulation::kWeak;
  options.refine = true;
  options.input_hold = InputHold::kAuto;
  summary.input_hold = InputHold::kLinear;
  summary.weak.windows = 77;
  summary.refinement.status = TrajectoryRefinementSummary::Status::kNoConvergence;
  summary.refinement.kept_start = true;
  summary.refinement.output_error_refined = std::numeric_limits<double>::infinity();
  summary.sg_automatic = true;
  summary.sg_selection.message = "window 21 by GCV";
  RecordIdentification(options, summary, &model);
  EXPECT_EQ(model.fit["weak_windows"], 77);
  EXPECT_EQ(model.fit["refinement"]["status"], "no convergence");
  EXPECT_EQ(model.fit["refinement"]["kept_start"], true);
  EXPECT_TRUE(model.fit["refinement"]["output_error_refined"].is_null());  // no infinity in JSON
  EXPECT_EQ(model.fit["standard_errors_kind"], "block-jackknife");
  EXPECT_EQ(model.options["input_hold"], "linear");
  EXPECT_EQ(model.options["input_hold_automatic"], true);
  EXPECT_EQ(model.options["refine"], "trajectory");
  EXPECT_EQ(model.options["sg_selection"], "window 21 by GCV");
}

}  // namespace
}  // namespace mfdc
