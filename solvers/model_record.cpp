#include "solvers/model_record.h"

#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/enum_names.h"

namespace mfdc {

namespace {

std::vector<double> ToVector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

// {target: {term: value}} over the model's active terms.
nlohmann::json PerTerm(const SparseModel& model, const Eigen::MatrixXd& values, const Eigen::MatrixXd& pattern) {
  const CandidateLibrary& library = model.library();
  nlohmann::json j = nlohmann::json::object();
  for (Eigen::Index k = 0; k < values.cols(); ++k) {
    nlohmann::json t = nlohmann::json::object();
    for (int r = 0; r < library.size(); ++r)
      if (pattern(r, k) != 0) t[library.term(r).name] = values(r, k);
    j[model.targets()[static_cast<size_t>(k)]] = std::move(t);
  }
  return j;
}

std::string RegressionStatus(const IdentifyOptions& options, const IdentifySummary& summary) {
  if (options.use_ensemble) return "ensemble";
  if (options.optimizer == SparseOptimizer::kStlsq) return std::string(NameOf(summary.stlsq.status));
  return std::string(NameOf(options.alpha_path >= 2 ? summary.path.status : summary.penalized.status));
}

nlohmann::json RefinementRecord(const TrajectoryRefinementSummary& r) {
  const auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"status", NameOf(r.status)},
          {"message", r.message},
          {"iterations", r.iterations},
          {"segments", r.segments},
          {"rms_before", ToVector(r.rms_before)},
          {"rms_after", ToVector(r.rms_after)},
          {"noise_std", r.noise_std},
          {"pruned_terms", r.pruned_terms},
          {"kept_start", r.kept_start},
          {"output_error_start", finite_or_null(r.output_error_start)},
          {"output_error_refined", finite_or_null(r.output_error_refined)},
          {"evaluation_segment_samples", r.evaluation_segment_samples}};
}

nlohmann::json FitRecord(const IdentifyOptions& options, const IdentifySummary& summary, const SparseModel& model) {
  nlohmann::json fit = {{"samples", summary.samples},
                        {"rows", summary.rows_used},
                        {"sample_time", summary.sample_time},
                        {"input_jumps", summary.input_jumps},
                        {"segments", summary.segments},
                        {"status", RegressionStatus(options, summary)},
                        {"residual_rms", ToVector(summary.residual_rms)},
                        {"full_residual_rms", ToVector(summary.full_residual_rms)},
                        {"warnings", summary.warnings}};
  if (options.optimizer == SparseOptimizer::kStlsq && !options.use_ensemble) {
    fit["sweeps"] = summary.stlsq.sweeps;
    fit["condition_number"] = summary.stlsq.condition_number;
    fit["threshold"] = ToVector(summary.stlsq.threshold);
    fit["threshold_path"] = summary.stlsq.path_length;
  }
  if (summary.standard_errors.size() > 0) fit["standard_errors"] = PerTerm(model, summary.standard_errors, model.coefficients());
  if (summary.standard_errors.size() > 0 || options.refine) fit["standard_errors_kind"] = summary.standard_errors_kind;
  if (options.alpha_path >= 2 && !summary.path.points.empty()) {
    nlohmann::json path = nlohmann::json::array();
    for (const auto& point : summary.path.points) {
      path.push_back({{"alpha", point.alpha}, {"active_terms", point.total_active}, {"residual_rms", ToVector(point.residual_rms)},
                      {"aic", point.total_aic}, {"bic", point.total_bic}});
    }
    fit["alpha_path"] = std::move(path);
    fit["alpha"] = summary.path.points[static_cast<size_t>(summary.path.best)].alpha;
  }
  if (options.use_ensemble) {
    // Every term some replicate selected, kept or not.
    const Eigen::MatrixXd selected = (summary.ensemble.inclusion_probability.array() > 0).cast<double>();
    fit["ensemble"] = {{"replicates_ok", summary.ensemble.replicates_ok},
                       {"replicates_failed", summary.ensemble.replicates_failed},
                       {"inclusion_threshold", options.ensemble.inclusion_threshold},
                       {"inclusion_probability", PerTerm(model, summary.ensemble.inclusion_probability, selected)},
                       {"coefficient_std", PerTerm(model, summary.ensemble.coefficient_std, selected)}};
  }
  if (options.formulation == Formulation::kWeak) fit["weak_windows"] = summary.weak.windows;
  if (options.refine) fit["refinement"] = RefinementRecord(summary.refinement);
  return fit;
}

nlohmann::json OptionsRecord(const IdentifyOptions& options, const IdentifySummary& summary, const SparseModel& model) {
  const bool dynamics = model.kind() == SparseModel::Kind::kDynamics;
  nlohmann::json o = {{"library", options.library},
                      {"target", dynamics ? "dynamics" : "inputs"},
                      {"formulation", NameOf(options.formulation)},
                      {"optimizer", NameOf(options.optimizer)},
                      {"threshold", options.stlsq.threshold_path >= 2 ? nlohmann::json("auto") : nlohmann::json(options.stlsq.threshold)},
                      {"threshold_path", options.stlsq.threshold_path},
                      {"keep_significant_t", options.stlsq.keep_significant_t},
                      {"normalize_columns", options.stlsq.normalize_columns},
                      {"max_sweeps", options.stlsq.max_sweeps},
                      {"ridge", options.stlsq.ridge},
                      {"sg_window", summary.sg_window},
                      {"sg_order", summary.sg_order},
                      {"sg_automatic", summary.sg_automatic},
                      {"derivative", options.derivative == DerivativeMethod::kSavitzkyGolay ? "savgol" : "central"},
                      {"split_at_input_jumps", options.split_at_input_jumps},
                      {"backend", NameOf(options.stlsq.backend)}};
  if (summary.sg_automatic) o["sg_selection"] = summary.sg_selection.message;
  if (options.optimizer != SparseOptimizer::kStlsq) {
    if (options.alpha_path < 2) o["alpha"] = options.penalized.alpha;
    if (options.optimizer == SparseOptimizer::kElasticNet) o["l1_ratio"] = options.penalized.l1_ratio;
    o["alpha_path"] = options.alpha_path;
  }
  if (options.formulation == Formulation::kWeak) {
    o["weak_window"] = summary.weak.window;
    o["weak_stride"] = summary.weak.stride;
    o["weak_test_order"] = summary.weak.test_order;
  }
  if (options.use_ensemble) {
    o["ensemble_replicates"] = options.ensemble.replicates;
    o["ensemble_blocks"] = options.ensemble.blocks;
    o["ensemble_dropout"] = options.ensemble.dropout;
    o["ensemble_seed"] = options.ensemble.seed;
  }
  if (options.refine) {
    o["refine"] = "trajectory";
    o["refine_segment_samples"] = summary.refinement.segment_samples;
    o["refine_segment_automatic"] = options.refinement.segment_samples == 0;
    o["refine_stride"] = options.refinement.stride;
  }
  // The weak form and the refinement integrate between samples, so they say how the input did.
  if (options.formulation == Formulation::kWeak || options.refine) {
    o["input_hold"] = NameOf(summary.input_hold);
    o["input_hold_automatic"] = options.input_hold == InputHold::kAuto;
  }
  if (!summary.units.empty()) {
    nlohmann::json units = nlohmann::json::object();
    for (const auto& [column, unit] : summary.units) units[column] = unit;
    o["units"] = std::move(units);
  }
  return o;
}

}  // namespace

void RecordIdentification(const IdentifyOptions& options, const IdentifySummary& summary, SparseModel* model) {
  model->fit = FitRecord(options, summary, *model);
  model->options = OptionsRecord(options, summary, *model);
}

}  // namespace mfdc
