#include "solvers/ensemble.h"

#include <fmt/format.h>

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <exception>
#include <utility>

#include "core/counter_random.h"
#include "core/error.h"
#include "core/parallel_for.h"

namespace mfdc {

namespace {

// The replicates' random numbers are SplitMix64 of (seed, replicate, counter), so each
// replicate's stream is fixed by its index whatever thread runs it.
constexpr auto Mix = SplitMix64;

class ReplicateStream {
 public:
  ReplicateStream(std::uint64_t seed, std::uint64_t replicate) : key_(Mix(Mix(seed) ^ (replicate + 0x3c6ef372ULL))) {}
  double Uniform() {  // [0, 1)
    return static_cast<double>(Mix(key_ ^ Mix(counter_++)) >> 11) * 0x1.0p-53;
  }
  // Uniform integer in [0, n).
  int Below(int n) { return std::min(n - 1, static_cast<int>(Uniform() * n)); }

 private:
  std::uint64_t key_;
  std::uint64_t counter_ = 0;
};

}  // namespace

ReducedOptimizer MakeStlsqOptimizer(const StlsqOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  return [options](const Eigen::Ref<const Eigen::MatrixXd>& R, int p, Eigen::Index rows, Eigen::MatrixXd* gamma,
                   std::string* message) {
    StlsqSummary summary;
    const bool ok = StlsqReduced(options, R, p, rows, gamma, &summary);
    if (message) *message = summary.message;
    return ok;
  };
}

bool EnsembleOptions::IsValid(std::string* error) const {
  if (replicates < 1) return Refuse(error, fmt::format("EnsembleOptions::replicates = {}: expected >= 1", replicates));
  if (blocks < 0) return Refuse(error, fmt::format("EnsembleOptions::blocks = {}: expected 0 or 1 (no bagging) or >= 2", blocks));
  if (!(dropout >= 0 && dropout < 1)) return Refuse(error, fmt::format("EnsembleOptions::dropout = {}: expected a number in [0, 1)", dropout));
  if (dropout_terms < 0) return Refuse(error, fmt::format("EnsembleOptions::dropout_terms = {}: expected >= 0", dropout_terms));
  if (dropout_terms > 0 && dropout > 0) {
    return Refuse(error, fmt::format("EnsembleOptions::dropout_terms = {} and EnsembleOptions::dropout = {}: give one of them, not both",
                            dropout_terms, dropout));
  }
  if (!(inclusion_threshold > 0 && inclusion_threshold <= 1)) {
    return Refuse(error, fmt::format("EnsembleOptions::inclusion_threshold = {}: expected a number in (0, 1]", inclusion_threshold));
  }
  if (!(min_success_fraction > 0 && min_success_fraction <= 1)) {
    return Refuse(error, fmt::format("EnsembleOptions::min_success_fraction = {}: expected a number in (0, 1]", min_success_fraction));
  }
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) {
    return Refuse(error, fmt::format("EnsembleOptions::rank_tolerance = {}: expected a number in (0, 1)", rank_tolerance));
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// RowBlockFactors

RowBlockFactors::RowBlockFactors(int cols, std::int64_t block_rows, int blocks, std::int64_t total_rows)
    : cols_(cols), total_rows_(total_rows), block_rows_(block_rows), planned_blocks_(blocks) {
  if (cols < 1) throw InputError(fmt::format("RowBlockFactors: {} columns, expected >= 1", cols));
}

RowBlockFactors::RowBlockFactors(int cols, int blocks, std::int64_t total_rows)
    : RowBlockFactors(cols, 0, 1, total_rows) {
  if (blocks < 1) throw InputError(fmt::format("RowBlockFactors: {} blocks, expected >= 1", blocks));
  if (total_rows < 0) throw InputError(fmt::format("RowBlockFactors: {} total rows, expected >= 0", total_rows));
  planned_blocks_ = static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>(blocks, total_rows)));
}

RowBlockFactors RowBlockFactors::WithBlockRows(int cols, std::int64_t block_rows) {
  if (block_rows < 1) throw InputError(fmt::format("RowBlockFactors: {} rows per block, expected >= 1", block_rows));
  return RowBlockFactors(cols, block_rows, 0, -1);
}

std::int64_t RowBlockFactors::BlockEnd(std::size_t b) const {
  const auto next = static_cast<std::int64_t>(b) + 1;
  if (total_rows_ < 0) return next * block_rows_;
  // floor((b + 1) m / B) without overflow for any m that fits a row count.
  const std::int64_t B = planned_blocks_;
  return (next / B) * total_rows_ + ((next % B) * total_rows_) / B;
}

void RowBlockFactors::AddRows(const Eigen::Ref<const Eigen::MatrixXd>& rows) {
  if (rows.cols() != cols_) {
    throw InputError(fmt::format("RowBlockFactors: rows have {} columns, expected {}", rows.cols(), cols_));
  }
  if (total_rows_ >= 0 && rows_ + rows.rows() > total_rows_) {
    throw InputError(fmt::format("RowBlockFactors: {} rows added after {}, more than the {} announced", rows.rows(),
                                 rows_, total_rows_));
  }
  Eigen::Index done = 0;
  while (done < rows.rows()) {
    // The block holding row rows_: the last one, or a new one when the last is full.
    if (factors_.empty() || rows_ >= BlockEnd(factors_.size() - 1)) factors_.emplace_back(cols_);
    const std::int64_t end = BlockEnd(factors_.size() - 1);
    const auto take = static_cast<Eigen::Index>(std::min<std::int64_t>(rows.rows() - done, end - rows_));
    factors_.back().AddRows(rows.middleRows(done, take));
    done += take;
    rows_ += take;
  }
}

int RowBlockFactors::blocks() const { return static_cast<int>(factors_.size()); }

StreamingQr RowBlockFactors::Full() const {
  StreamingQr full(cols_);
  for (const auto& f : factors_) full.Merge(f);
  return full;
}

namespace {

// The least-squares coefficients (p x n) on the factor R of [Theta | Y], each target k on the
// terms where support(:, k) is non-zero, columns scaled to unit norm for the solve; false when
// those columns are dependent.
bool SupportFit(const Eigen::MatrixXd& R, int p, const Eigen::Ref<const Eigen::MatrixXd>& support, Eigen::MatrixXd* g) {
  const Eigen::Index n = R.cols() - p;
  *g = Eigen::MatrixXd::Zero(p, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    std::vector<Eigen::Index> active;
    for (int j = 0; j < p; ++j)
      if (support(j, k) != 0) active.push_back(j);
    if (active.empty()) continue;
    const auto s = static_cast<Eigen::Index>(active.size());
    Eigen::MatrixXd A(R.rows(), s);
    for (Eigen::Index i = 0; i < s; ++i) A.col(i) = R.col(active[static_cast<size_t>(i)]);
    Eigen::VectorXd norms = A.colwise().norm().transpose();
    if (!(norms.minCoeff() > 0)) return false;
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A * norms.cwiseInverse().asDiagonal());
    if (qr.rank() < s) return false;
    const Eigen::VectorXd x = qr.solve(R.col(p + k)).cwiseQuotient(norms);
    for (Eigen::Index i = 0; i < s; ++i) (*g)(active[static_cast<size_t>(i)], k) = x[i];
  }
  return g->allFinite();
}

}  // namespace

std::vector<StreamingQr> LeaveOneOutFactors(const std::vector<StreamingQr>& blocks) {
  const int B = static_cast<int>(blocks.size());
  if (B == 0) return {};
  const int c = static_cast<int>(blocks.front().R().cols());
  // Prefix and suffix merges: 3B merges instead of B^2.
  std::vector<StreamingQr> prefix(static_cast<size_t>(B) + 1, StreamingQr(c)), suffix(static_cast<size_t>(B) + 1, StreamingQr(c));
  for (int b = 0; b < B; ++b) {
    prefix[static_cast<size_t>(b) + 1] = prefix[static_cast<size_t>(b)];
    prefix[static_cast<size_t>(b) + 1].Merge(blocks[static_cast<size_t>(b)]);
  }
  for (int b = B - 1; b >= 0; --b) {
    suffix[static_cast<size_t>(b)] = suffix[static_cast<size_t>(b) + 1];
    suffix[static_cast<size_t>(b)].Merge(blocks[static_cast<size_t>(b)]);
  }
  std::vector<StreamingQr> without(static_cast<size_t>(B), StreamingQr(c));
  for (int b = 0; b < B; ++b) {
    without[static_cast<size_t>(b)] = prefix[static_cast<size_t>(b)];
    without[static_cast<size_t>(b)].Merge(suffix[static_cast<size_t>(b) + 1]);
  }
  return without;
}

Eigen::MatrixXd JackknifeStandardErrors(const std::vector<StreamingQr>& without_each, int p,
                                        const Eigen::Ref<const Eigen::MatrixXd>& support) {
  const int B = static_cast<int>(without_each.size());
  if (B < 3 || p > kMaxJackknifeTerms) return {};
  const int c = static_cast<int>(without_each.front().R().cols());
  if (p >= c || support.rows() != p || support.cols() != c - p) return {};
  std::vector<Eigen::MatrixXd> fits(static_cast<size_t>(B));
  for (int b = 0; b < B; ++b) {
    if (!SupportFit(without_each[static_cast<size_t>(b)].R(), p, support, &fits[static_cast<size_t>(b)])) return {};
  }
  Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(p, c - p);
  for (const auto& g : fits) mean += g / B;
  Eigen::MatrixXd spread = Eigen::MatrixXd::Zero(p, c - p);
  for (const auto& g : fits) spread += (g - mean).cwiseAbs2();
  return (spread * (static_cast<double>(B - 1) / B)).cwiseSqrt();
}

RowBlockFactors MakeRowBlockFactors(const Eigen::Ref<const Eigen::MatrixXd>& A, int blocks) {
  const std::int64_t m = A.rows();
  RowBlockFactors out(static_cast<int>(A.cols()), std::max(blocks, 1), m);
  // The block boundaries AddRows would use; each block is reduced on its own thread.
  const int B = out.planned_blocks_;
  std::vector<std::int64_t> start(static_cast<size_t>(B) + 1, 0);
  for (int b = 0; b < B; ++b) start[static_cast<size_t>(b) + 1] = out.BlockEnd(static_cast<size_t>(b));
  std::vector<StreamingQr> factors(static_cast<size_t>(B), StreamingQr(static_cast<int>(A.cols())));
  parallel_for(0, B, [&](std::int64_t b) {
    const auto s = static_cast<Eigen::Index>(start[static_cast<size_t>(b)]);
    const auto e = static_cast<Eigen::Index>(start[static_cast<size_t>(b) + 1]);
    constexpr Eigen::Index kChunk = 4096;  // bounded scratch copy per fold
    for (Eigen::Index r = s; r < e; r += kChunk) factors[static_cast<size_t>(b)].AddRows(A.middleRows(r, std::min(kChunk, e - r)));
  });
  for (auto& f : factors) {
    if (f.rows() == 0) continue;
    out.rows_ += f.rows();
    out.factors_.push_back(std::move(f));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// FitEnsemble

namespace {

struct ReplicateOutcome {
  EnsembleReplicate replicate;
  std::exception_ptr error;
};

// Median of v (non-empty; reordered).
double Median(std::vector<double>& v) {
  const size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  const double upper = v[h];
  if (v.size() % 2 == 1) return upper;
  const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h));
  return 0.5 * (lower + upper);
}

}  // namespace

bool FitEnsemble(const EnsembleOptions& options, const RowBlockFactors& factors, int p,
                 const ReducedOptimizer& optimizer, Eigen::MatrixXd* gamma, EnsembleSummary* summary) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const int c = factors.cols();
  const int n = c - p;
  if (p < 1 || n < 1) {
    throw InputError(fmt::format("FitEnsemble: {} library terms for factors of {} columns (expected 1 <= p < {})", p,
                                 c, c));
  }
  if (factors.blocks() == 0) throw InputError("FitEnsemble: no rows");
  const bool bagging = options.blocks >= 2;
  if (bagging && factors.blocks() < 2) {
    throw InputError(fmt::format("EnsembleOptions::blocks = {}: the data holds only {} row block ({} rows); bagging needs >= 2",
                                 options.blocks, factors.blocks(), factors.rows()));
  }
  if (options.dropout_terms >= p) {
    throw InputError(fmt::format("EnsembleOptions::dropout_terms = {}: expected fewer than the {} library terms",
                                 options.dropout_terms, p));
  }
  if (!optimizer) throw InputError("FitEnsemble: no optimizer");

  const StreamingQr full = factors.Full();
  const int B = factors.blocks();
  const bool dropping = options.dropout > 0 || options.dropout_terms > 0;

  std::vector<ReplicateOutcome> outcomes(static_cast<size_t>(options.replicates));
  parallel_for(
      0, options.replicates,
      [&](std::int64_t r) {
        ReplicateOutcome& out = outcomes[static_cast<size_t>(r)];
        EnsembleReplicate& rep = out.replicate;
        try {
          ReplicateStream stream(options.seed, static_cast<std::uint64_t>(r));
          // Bagging: B blocks with replacement; block b drawn c_b times enters as sqrt(c_b) R_b.
          Eigen::MatrixXd R;
          if (bagging) {
            rep.block_counts.assign(static_cast<size_t>(B), 0);
            for (int i = 0; i < B; ++i) ++rep.block_counts[static_cast<size_t>(stream.Below(B))];
            StreamingQr qr(c);
            Eigen::MatrixXd scaled;
            for (int b = 0; b < B; ++b) {
              const int count = rep.block_counts[static_cast<size_t>(b)];
              if (count == 0) continue;
              const StreamingQr& f = factors.block(b);
              scaled = std::sqrt(static_cast<double>(count)) * f.R();
              qr.AddRowsInPlace(scaled);
              rep.rows += count * f.rows();
            }
            R = qr.R();
          } else {
            R = full.R();
            rep.rows = full.rows();
          }
          // Dropout: the offered terms S; [R_S | R_Y] re-triangularized.
          rep.offered.assign(static_cast<size_t>(p), true);
          if (options.dropout > 0) {
            for (int j = 0; j < p; ++j) rep.offered[static_cast<size_t>(j)] = stream.Uniform() >= options.dropout;
          } else if (options.dropout_terms > 0) {
            std::vector<int> order(static_cast<size_t>(p));
            for (int j = 0; j < p; ++j) order[static_cast<size_t>(j)] = j;
            for (int i = 0; i < options.dropout_terms; ++i) {  // partial Fisher-Yates
              const int k = i + stream.Below(p - i);
              std::swap(order[static_cast<size_t>(i)], order[static_cast<size_t>(k)]);
              rep.offered[static_cast<size_t>(order[static_cast<size_t>(i)])] = false;
            }
          }
          std::vector<int> kept;
          for (int j = 0; j < p; ++j)
            if (rep.offered[static_cast<size_t>(j)]) kept.push_back(j);
          const int s = static_cast<int>(kept.size());
          rep.gamma = Eigen::MatrixXd::Zero(p, n);
          if (s == 0) {  // every term dropped: the empty model, nothing to fit
            rep.fitted = true;
            return;
          }
          if (dropping && s < p) {
            Eigen::MatrixXd columns(c, s + n);
            for (int i = 0; i < s; ++i) columns.col(i) = R.col(kept[static_cast<size_t>(i)]);
            columns.rightCols(n) = R.rightCols(n);
            StreamingQr sub(s + n);
            sub.AddRowsInPlace(columns);
            R = sub.R();
          }
          Eigen::MatrixXd g;
          std::string message;
          if (!optimizer(R, s, rep.rows, &g, &message)) {
            rep.message = message.empty() ? "optimizer failed" : message;
            rep.gamma.resize(0, 0);
            return;
          }
          if (g.rows() != s || g.cols() != n || !g.allFinite()) {
            rep.message = fmt::format("optimizer returned a {} x {} Gamma{} (expected {} x {})", g.rows(), g.cols(),
                                      g.allFinite() ? "" : " with non-finite values", s, n);
            rep.gamma.resize(0, 0);
            return;
          }
          for (int i = 0; i < s; ++i) rep.gamma.row(kept[static_cast<size_t>(i)]) = g.row(i);
          rep.fitted = true;
        } catch (...) {
          out.error = std::current_exception();
        }
      },
      /*dynamic=*/true);
  for (const auto& o : outcomes)
    if (o.error) std::rethrow_exception(o.error);

  // Statistics, serially in replicate order (deterministic).
  EnsembleSummary sum;
  sum.offered = Eigen::VectorXi::Zero(p);
  Eigen::MatrixXd selected = Eigen::MatrixXd::Zero(p, n);
  std::vector<std::vector<double>> values(static_cast<size_t>(p) * static_cast<size_t>(n));
  for (auto& o : outcomes) {
    EnsembleReplicate& rep = o.replicate;
    if (!rep.fitted) {
      ++sum.replicates_failed;
      if (sum.first_failure.empty()) sum.first_failure = rep.message;
      continue;
    }
    ++sum.replicates_ok;
    for (int j = 0; j < p; ++j) {
      if (!rep.offered[static_cast<size_t>(j)]) continue;
      ++sum.offered[j];
      for (int k = 0; k < n; ++k) {
        if (rep.gamma(j, k) == 0) continue;
        selected(j, k) += 1;
        values[static_cast<size_t>(k) * static_cast<size_t>(p) + static_cast<size_t>(j)].push_back(rep.gamma(j, k));
      }
    }
  }
  sum.inclusion_probability = Eigen::MatrixXd::Zero(p, n);
  sum.coefficient_mean = Eigen::MatrixXd::Zero(p, n);
  sum.coefficient_std = Eigen::MatrixXd::Zero(p, n);
  sum.coefficient_median = Eigen::MatrixXd::Zero(p, n);
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < p; ++j) {
      if (sum.offered[j] > 0) sum.inclusion_probability(j, k) = selected(j, k) / sum.offered[j];
      auto& v = values[static_cast<size_t>(k) * static_cast<size_t>(p) + static_cast<size_t>(j)];
      if (v.empty()) continue;
      double mean = 0;
      for (double x : v) mean += x;
      mean /= static_cast<double>(v.size());
      double ss = 0;
      for (double x : v) ss += (x - mean) * (x - mean);
      sum.coefficient_mean(j, k) = mean;
      if (v.size() >= 2) sum.coefficient_std(j, k) = std::sqrt(ss / static_cast<double>(v.size() - 1));
      sum.coefficient_median(j, k) = Median(v);
    }
  }
  for (auto& o : outcomes) sum.replicates.push_back(std::move(o.replicate));

  const int needed = static_cast<int>(std::ceil(options.min_success_fraction * options.replicates - 1e-9));
  if (sum.replicates_ok < needed) {
    sum.status = EnsembleSummary::Status::kTooFewReplicates;
    sum.message = fmt::format("only {} of {} replicates succeeded (ensemble-min-success = {} needs {}); first failure: {}",
                              sum.replicates_ok, options.replicates, options.min_success_fraction, needed,
                              sum.first_failure);
    *summary = std::move(sum);
    return false;
  }

  // The final model: per target, the terms with inclusion probability >= the threshold.
  Eigen::MatrixXd final_gamma = Eigen::MatrixXd::Zero(p, n);
  const Eigen::MatrixXd& Rf = full.R();
  int kept_total = 0;
  for (int k = 0; k < n; ++k) {
    std::vector<int> kept;
    for (int j = 0; j < p; ++j)
      if (sum.offered[j] > 0 && sum.inclusion_probability(j, k) >= options.inclusion_threshold) kept.push_back(j);
    kept_total += static_cast<int>(kept.size());
    if (kept.empty()) continue;
    if (options.coefficients == EnsembleCoefficients::kMedian) {
      for (int j : kept) final_gamma(j, k) = sum.coefficient_median(j, k);
      continue;
    }
    // Refit: least squares of target k on the kept columns of the full factor (exact).
    const auto s = static_cast<Eigen::Index>(kept.size());
    Eigen::MatrixXd A(c, s);
    for (Eigen::Index i = 0; i < s; ++i) A.col(i) = Rf.col(kept[static_cast<size_t>(i)]);
    const RankCheck rank = CheckRank(A, options.rank_tolerance);
    if (!rank.full_rank || full.rows() < s) {
      std::string terms;
      for (int j : kept) terms += (terms.empty() ? "" : ", ") + std::to_string(j);
      sum.status = EnsembleSummary::Status::kRefitRankDeficient;
      sum.message = fmt::format("the kept terms {{{}}} of target {} are rank deficient on the full data (rank {} of {}, "
                                "condition number {:.3g}); no model",
                                terms, k, rank.rank, s, rank.condition_number);
      *summary = std::move(sum);
      return false;
    }
    const Eigen::VectorXd x = A.colPivHouseholderQr().solve(Rf.col(p + k));
    for (Eigen::Index i = 0; i < s; ++i) final_gamma(kept[static_cast<size_t>(i)], k) = x[i];
  }
  // Residuals on the full factor: ||Theta g - y|| = ||R_Theta g - R_y||.
  sum.residual_rms.resize(n);
  for (int k = 0; k < n; ++k) {
    const double rss = (Rf.leftCols(p) * final_gamma.col(k) - Rf.col(p + k)).squaredNorm();
    sum.residual_rms[k] = std::sqrt(rss / static_cast<double>(std::max<std::int64_t>(full.rows(), 1)));
  }
  sum.status = EnsembleSummary::Status::kFitted;
  sum.gamma = final_gamma;
  sum.message = fmt::format("{} of {} replicates succeeded; {} terms kept over {} targets (inclusion >= {}, {})",
                            sum.replicates_ok, options.replicates, kept_total, n, options.inclusion_threshold,
                            NameOf(options.coefficients));
  *gamma = std::move(final_gamma);
  *summary = std::move(sum);
  return true;
}

}  // namespace mfdc
