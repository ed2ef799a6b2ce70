#include "solvers/joint_regression.h"

#include <fmt/format.h>

#include <Eigen/QR>
#include <chrono>
#include <cmath>

#include "core/error.h"
#include "core/progress.h"
#include "solvers/least_squares.h"

namespace mfdc {

bool JointStlsqOptions::IsValid(Eigen::Index unknowns, std::string* error) const {
  if (static_cast<Eigen::Index>(threshold.size()) != unknowns) {
    return Refuse(error, fmt::format("JointStlsqOptions::threshold: {} values for {} unknowns", threshold.size(), unknowns));
  }
  for (size_t j = 0; j < threshold.size(); ++j) {
    if (!(std::isfinite(threshold[j]) && threshold[j] >= 0)) {
      return Refuse(error, fmt::format("JointStlsqOptions::threshold = {} (unknown {}): expected a finite number >= 0", threshold[j], j));
    }
  }
  if (max_sweeps < 1) return Refuse(error, fmt::format("JointStlsqOptions::max_sweeps = {}: expected >= 1", max_sweeps));
  return true;
}

namespace {

// Where each global unknown occurs: (block, local column), blocks in increasing order.
std::vector<std::vector<std::pair<int, int>>> Occurrences(const std::vector<JointBlock>& blocks, Eigen::Index unknowns) {
  std::vector<std::vector<std::pair<int, int>>> at(static_cast<size_t>(unknowns));
  for (size_t b = 0; b < blocks.size(); ++b) {
    const auto& columns = blocks[b].columns;
    for (size_t l = 0; l < columns.size(); ++l) {
      at[static_cast<size_t>(columns[l])].emplace_back(static_cast<int>(b), static_cast<int>(l));
    }
  }
  return at;
}

void CheckBlocks(const std::vector<JointBlock>& blocks, Eigen::Index unknowns) {
  std::vector<Eigen::Index> seen(static_cast<size_t>(unknowns), -1);
  for (size_t b = 0; b < blocks.size(); ++b) {
    const auto c = static_cast<Eigen::Index>(blocks[b].columns.size());
    if (blocks[b].R.rows() != c + 1 || blocks[b].R.cols() != c + 1) {
      throw InputError(fmt::format("joint regression: block {} has {} columns but a {} x {} factor (expected {} x {})", b, c,
                                   blocks[b].R.rows(), blocks[b].R.cols(), c + 1, c + 1));
    }
    for (Eigen::Index g : blocks[b].columns) {
      if (g < 0 || g >= unknowns) {
        throw InputError(fmt::format("joint regression: block {} names unknown {} of {}", b, g, unknowns));
      }
      if (seen[static_cast<size_t>(g)] == static_cast<Eigen::Index>(b)) {
        throw InputError(fmt::format("joint regression: block {} names unknown {} twice", b, g));
      }
      seen[static_cast<size_t>(g)] = static_cast<Eigen::Index>(b);
    }
  }
}

void Assemble(const std::vector<JointBlock>& blocks, const std::vector<std::vector<std::pair<int, int>>>& at,
              const std::vector<Eigen::Index>& active, Eigen::SparseMatrix<double>* A, Eigen::VectorXd* b) {
  std::vector<Eigen::Index> offset(blocks.size() + 1, 0);
  for (size_t k = 0; k < blocks.size(); ++k) offset[k + 1] = offset[k] + static_cast<Eigen::Index>(blocks[k].columns.size());
  const Eigen::Index rows = offset.back(), cols = static_cast<Eigen::Index>(active.size());
  // Compressed column form directly: count, then fill (the rows of a column are in block order,
  // and within a block in increasing order, so they come out sorted).
  std::vector<Eigen::Index> outer(static_cast<size_t>(cols) + 1, 0);
  for (Eigen::Index a = 0; a < cols; ++a) {
    Eigen::Index count = 0;
    for (const auto& [blk, l] : at[static_cast<size_t>(active[static_cast<size_t>(a)])]) {
      const auto& R = blocks[static_cast<size_t>(blk)].R;
      for (int r = 0; r <= l; ++r) count += R(r, l) != 0.0;
    }
    outer[static_cast<size_t>(a) + 1] = outer[static_cast<size_t>(a)] + count;
  }
  A->resize(rows, cols);
  A->resizeNonZeros(outer.back());
  for (Eigen::Index a = 0; a <= cols; ++a) A->outerIndexPtr()[a] = static_cast<int>(outer[static_cast<size_t>(a)]);
  int* inner = A->innerIndexPtr();
  double* value = A->valuePtr();
  for (Eigen::Index a = 0; a < cols; ++a) {
    Eigen::Index q = outer[static_cast<size_t>(a)];
    for (const auto& [blk, l] : at[static_cast<size_t>(active[static_cast<size_t>(a)])]) {
      const auto& R = blocks[static_cast<size_t>(blk)].R;
      for (int r = 0; r <= l; ++r) {
        if (R(r, l) == 0.0) continue;
        inner[q] = static_cast<int>(offset[static_cast<size_t>(blk)] + r);
        value[q] = R(r, l);
        ++q;
      }
    }
  }
  b->resize(rows);
  for (size_t k = 0; k < blocks.size(); ++k) {
    const auto c = static_cast<Eigen::Index>(blocks[k].columns.size());
    b->segment(offset[k], c) = blocks[k].R.col(c).head(c);
  }
}

}  // namespace

void AssembleJointSystem(const std::vector<JointBlock>& blocks, Eigen::Index unknowns,
                         const std::vector<Eigen::Index>& active, Eigen::SparseMatrix<double>* A,
                         Eigen::VectorXd* b) {
  CheckBlocks(blocks, unknowns);
  std::vector<Eigen::Index> all;
  const std::vector<Eigen::Index>* columns = &active;
  if (active.empty()) {
    all.resize(static_cast<size_t>(unknowns));
    for (Eigen::Index j = 0; j < unknowns; ++j) all[static_cast<size_t>(j)] = j;
    columns = &all;
  }
  Assemble(blocks, Occurrences(blocks, unknowns), *columns, A, b);
}

Eigen::VectorXd SolveJointLeastSquares(JointSolver solver, const Eigen::SparseMatrix<double>& A,
                                       const Eigen::Ref<const Eigen::VectorXd>& b, Eigen::Index* rank,
                                       std::vector<Eigen::Index>* dead) {
  // Unit columns: SPQR's dead-column tolerance (and the dense one) then judge directions, not units.
  Eigen::VectorXd scale(A.cols());
  for (Eigen::Index j = 0; j < A.cols(); ++j) {
    const double norm = A.col(j).norm();
    scale[j] = norm > 0 ? 1.0 / norm : 1.0;
  }
  const Eigen::SparseMatrix<double> As = A * scale.asDiagonal();
  Eigen::VectorXd x;
  std::vector<Eigen::Index> dependent;
  Eigen::Index r = 0;
  if (solver == JointSolver::kSparseQr) {
    SparseQrSolution s = SolveSparseQrRankRevealing(As, b);
    x = std::move(s.x);
    r = s.rank;
    dependent = std::move(s.dead);
  } else {
    const Eigen::MatrixXd dense = As;
    Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(dense.rows(), dense.cols());
    // The tolerance SPQR uses by default, so both judge rank alike.
    qr.setThreshold(20.0 * static_cast<double>(A.rows() + A.cols()) * std::numeric_limits<double>::epsilon());
    qr.compute(dense);
    r = qr.rank();
    x = qr.solve(b);
    for (Eigen::Index k = r; k < A.cols(); ++k) dependent.push_back(qr.colsPermutation().indices()[k]);
    for (Eigen::Index j : dependent) x[j] = 0;
  }
  if (rank) *rank = r;
  if (dead) *dead = std::move(dependent);
  return scale.asDiagonal() * x;
}

bool JointStlsq(const JointStlsqOptions& options, const std::vector<JointBlock>& blocks, Eigen::Index unknowns,
                Eigen::VectorXd* x, JointStlsqSummary* summary, const std::function<std::string(Eigen::Index)>& name) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  *summary = JointStlsqSummary{};
  std::string error;
  if (!options.IsValid(unknowns, &error)) throw InputError("joint regression: " + error);
  CheckBlocks(blocks, unknowns);
  const auto at = Occurrences(blocks, unknowns);
  summary->unknowns = unknowns;
  for (const auto& blk : blocks) summary->data_rows += blk.rows;
  for (Eigen::Index g = 0; g < unknowns; ++g) {
    if (at[static_cast<size_t>(g)].empty()) {
      throw InputError(fmt::format("joint regression: unknown {} appears in no block", name ? name(g) : std::to_string(g)));
    }
  }
  double constant = 0;  // the residual no choice of x removes: sum_b R_b(c, c)^2
  for (const auto& blk : blocks) constant += blk.R(blk.R.rows() - 1, blk.R.cols() - 1) * blk.R(blk.R.rows() - 1, blk.R.cols() - 1);

  std::vector<Eigen::Index> active(static_cast<size_t>(unknowns));
  for (Eigen::Index j = 0; j < unknowns; ++j) active[static_cast<size_t>(j)] = j;
  Eigen::VectorXd result = Eigen::VectorXd::Zero(unknowns);
  Eigen::SparseMatrix<double> A;
  Eigen::VectorXd b;
  summary->status = JointStlsqSummary::Status::kMaxSweeps;
  for (int sweep = 0; sweep < options.max_sweeps; ++sweep) {
    BeginProgressStage(fmt::format("joint sparse regression, sweep {} of at most {}", sweep + 1, options.max_sweeps));
    Assemble(blocks, at, active, &A, &b);
    Eigen::Index rank = 0;
    std::vector<Eigen::Index> dead;
    const Eigen::VectorXd xa = SolveJointLeastSquares(options.solver, A, b, &rank, &dead);
    summary->sweeps = sweep + 1;
    if (sweep == 0) {
      summary->rows = A.rows();
      summary->nonzeros = A.nonZeros();
      summary->rank = rank;
      summary->seconds_first_sweep = std::chrono::duration<double>(Clock::now() - start).count();
      if (!dead.empty()) {
        summary->status = JointStlsqSummary::Status::kRankDeficient;
        for (Eigen::Index k : dead) summary->dependent.push_back(active[static_cast<size_t>(k)]);
        std::string list;
        const size_t shown = std::min<size_t>(summary->dependent.size(), 8);
        for (size_t k = 0; k < shown; ++k) {
          const Eigen::Index g = summary->dependent[k];
          list += (k ? ", " : "") + (name ? name(g) : std::to_string(g));
        }
        if (shown < summary->dependent.size()) list += fmt::format(" and {} more", summary->dependent.size() - shown);
        summary->message = fmt::format(
            "the joint system is rank deficient: rank {} of {} unknowns; not determined by the data: {} (a candidate "
            "neighbour whose states never differ from the agent's, or terms that coincide on these logs)",
            rank, unknowns, list);
        summary->seconds = std::chrono::duration<double>(Clock::now() - start).count();
        return false;
      }
    }
    result.setZero();
    for (size_t k = 0; k < active.size(); ++k) result[active[k]] = xa[static_cast<Eigen::Index>(k)];
    std::vector<Eigen::Index> kept;
    for (Eigen::Index g : active) {
      if (std::abs(result[g]) >= options.threshold[static_cast<size_t>(g)]) kept.push_back(g);
    }
    if (kept.size() == active.size()) {
      summary->status = JointStlsqSummary::Status::kConverged;
      summary->residual_sum_of_squares = (A * xa - b).squaredNorm() + constant;
      break;
    }
    for (Eigen::Index g : active) {
      if (std::abs(result[g]) < options.threshold[static_cast<size_t>(g)]) result[g] = 0;
    }
    active = std::move(kept);
    if (active.empty()) {
      summary->status = JointStlsqSummary::Status::kConverged;
      summary->residual_sum_of_squares = b.squaredNorm() + constant;
      break;
    }
  }
  if (summary->status == JointStlsqSummary::Status::kMaxSweeps) {
    // The last refit's thresholded values: evaluate their residual on the full system.
    std::vector<Eigen::Index> all(static_cast<size_t>(unknowns));
    for (Eigen::Index j = 0; j < unknowns; ++j) all[static_cast<size_t>(j)] = j;
    Assemble(blocks, at, all, &A, &b);
    summary->residual_sum_of_squares = (A * result - b).squaredNorm() + constant;
  }
  summary->active = (result.array() != 0).count();
  summary->seconds = std::chrono::duration<double>(Clock::now() - start).count();
  summary->message = fmt::format("{} after {} sweep{}: {} of {} unknowns active; {} x {} compressed system ({} non-zeros) "
                                 "from {} data rows",
                                 summary->status == JointStlsqSummary::Status::kConverged ? "converged" : "still changing",
                                 summary->sweeps, summary->sweeps == 1 ? "" : "s", summary->active, unknowns, summary->rows,
                                 unknowns, summary->nonzeros, summary->data_rows);
  *x = std::move(result);
  return true;
}

}  // namespace mfdc
