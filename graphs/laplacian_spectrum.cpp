// GCC 12 reports -Wmaybe-uninitialized false positives inside its own AVX-512 intrinsics when it
// inlines Eigen's dense kernels with -march=native; they drown real warnings, so they are off here.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "graphs/laplacian_spectrum.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/error.h"
#include "graphs/lanczos.h"
#include "graphs/laplacian_operator.h"
#include "solvers/internal/cholmod_views.h"

namespace mfdc {

namespace {

using Index = Eigen::Index;

LanczosSummary RunLanczos(const LaplacianOperator& m, bool deflate,
                          const LaplacianSpectrumOptions& options, const char* what,
                          bool want_smallest = true) {
  LanczosOptions lanczos;
  lanczos.tolerance = options.lanczos_tolerance;
  lanczos.max_iterations = options.lanczos_max_iterations;
  lanczos.deflate_constant = deflate;
  lanczos.want_smallest = want_smallest;
  LanczosSummary summary = LanczosExtremeEigenvalues(m, lanczos);
  if (summary.termination() != Termination::kSuccess) {
    // No advice naming options here: the command line has no Lanczos settings to raise.
    throw NumericalError(fmt::format(
        "{} (for {}): the spectrum is too clustered at this end for Lanczos on {} agents",
        summary.message, what, m.rows()));
  }
  return summary;
}

// Sparse Cholesky factor of an SPD matrix by CHOLMOD, for shift-invert Lanczos: built only when
// CHOLMOD's symbolic analysis (AMD/METIS ordering) predicts at most kShiftInvertMaxFlops floating-
// point operations, so that paths, rings and lattices (narrow separators, factors of O(N) entries)
// get it and expanders (small worlds, random graphs: quadratic fill, see the header) do not.
constexpr double kShiftInvertMaxFlops = 2e9;
// Iterations of the first, plain Lanczos run on a symmetric Laplacian (see SymmetricSpectrum).
constexpr Eigen::Index kQuickLanczosIterations = 1000;

class SparseCholesky {
 public:
  explicit SparseCholesky(const Eigen::SparseMatrix<double>& spd)
      : lower_(Eigen::SparseMatrix<double>(spd.triangularView<Eigen::Lower>()), /*stype=*/-1) {
    cholmod_.cc.print = 0;  // a matrix that is not positive definite is an answer here, not a warning to print
    factor_ = cholmod_l_analyze(&lower_.view, &cholmod_.cc);
    if (factor_ == nullptr || !(cholmod_.cc.fl <= kShiftInvertMaxFlops)) return;
    if (!cholmod_l_factorize(&lower_.view, factor_, &cholmod_.cc) || cholmod_.cc.status != CHOLMOD_OK ||
        factor_->minor < factor_->n)
      return;
    ok_ = true;
  }
  ~SparseCholesky() {
    if (factor_ != nullptr) cholmod_l_free_factor(&factor_, &cholmod_.cc);
  }
  SparseCholesky(const SparseCholesky&) = delete;
  SparseCholesky& operator=(const SparseCholesky&) = delete;

  /// Whether the factor was cheap enough to build and the matrix positive definite.
  bool ok() const { return ok_; }
  Index rows() const { return lower_.owned.rows(); }

  /// x = M^-1 b (rows() entries each; may alias).
  void Solve(const double* b, double* x) {
    Eigen::VectorXd rhs = Eigen::Map<const Eigen::VectorXd>(b, rows());
    cholmod_dense d = internal::CholmodDenseView(rhs);
    cholmod_dense* solution = cholmod_l_solve(CHOLMOD_A, factor_, &d, &cholmod_.cc);
    if (solution == nullptr) throw NumericalError("CHOLMOD solve failed in shift-invert Lanczos");
    std::copy_n(static_cast<const double*>(solution->x), rows(), x);
    cholmod_l_free_dense(&solution, &cholmod_.cc);
  }

 private:
  internal::Cholmod cholmod_;  // declared first: started before the view's factor, finished last
  internal::CholmodSparseView lower_;
  cholmod_factor* factor_ = nullptr;
  bool ok_ = false;
};

// Shift-invert Lanczos: the smallest eigenvalue of an SPD M as 1 / the largest Ritz value of M^-1,
// or (grounded) lambda_2 of a connected Laplacian L (N >= 3) as 1 / the largest of L^+ on 1^perp.
// L^+ is applied through the grounded Laplacian L_g (L without its last row and column, SPD for a
// connected graph): for b with sum b = 0, x = [L_g^-1 b_(0..N-2); 0] solves L x = b (the last row
// follows from the others, the columns of L summing to 0), and x - mean(x) = L^+ b. Clustered small
// eigenvalues (lambda_3 / lambda_2 ~ 4 on a path or ring lattice, where plain Lanczos needs ~ N
// steps) are then well separated ends of the inverse spectrum. Returns NaN when the factor is too
// expensive (see SparseCholesky).
double SmallestByShiftInvert(const Eigen::SparseMatrix<double>& m, bool grounded,
                             const LaplacianSpectrumOptions& options, const char* what, Index* operations) {
  const Index n = m.rows();
  SparseCholesky factor(grounded ? Eigen::SparseMatrix<double>(m.topLeftCorner(n - 1, n - 1)) : m);
  if (!factor.ok()) return std::numeric_limits<double>::quiet_NaN();
  LanczosOptions lanczos;
  lanczos.tolerance = options.lanczos_tolerance;
  lanczos.max_iterations = std::min<Index>(options.lanczos_max_iterations, n);
  lanczos.deflate_constant = grounded;
  lanczos.want_smallest = false;
  const LanczosSummary summary = LanczosExtremeEigenvalues(
      n,
      [&](const double* b, double* x) {
        factor.Solve(b, x);
        if (!grounded) return;
        x[n - 1] = 0;
        Eigen::Map<Eigen::VectorXd> v(x, n);
        v.array() -= v.mean();
      },
      lanczos);
  *operations += summary.iterations;
  if (summary.termination() != Termination::kSuccess || !(summary.largest > 0)) {
    throw NumericalError(fmt::format("shift-invert {} (for {} = 1 / largest)", summary.message, what));
  }
  return 1.0 / summary.largest;
}

bool HasSymmetricAdjacency(const Graph& graph) {
  if (!graph.directed()) return true;
  const Graph::Adjacency& a = graph.adjacency();
  const Graph::Adjacency at = a.transpose();
  const Index nnz = a.nonZeros();
  return at.nonZeros() == nnz &&
         std::equal(a.outerIndexPtr(), a.outerIndexPtr() + a.outerSize() + 1, at.outerIndexPtr()) &&
         std::equal(a.innerIndexPtr(), a.innerIndexPtr() + nnz, at.innerIndexPtr()) &&
         std::equal(a.valuePtr(), a.valuePtr() + nnz, at.valuePtr());
}

std::string JoinSizes(const std::vector<Index>& sizes) {
  constexpr std::size_t kShown = 10;
  std::string text;
  for (std::size_t i = 0; i < std::min(kShown, sizes.size()); ++i)
    text += fmt::format("{}{}", i ? ", " : "", sizes[i]);
  if (sizes.size() > kShown) text += fmt::format(", ... {} more", sizes.size() - kShown);
  return text;
}

void CheckCommon(const Graph& graph, const LaplacianSpectrumOptions& options, bool tracking) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("LaplacianSpectrumOptions: " + error);
  // Tracking pins agents to the leader, so one agent alone can track; consensus needs two.
  if (graph.num_nodes() < (tracking ? 1 : 2)) {
    throw InputError(fmt::format("{} needs at least {} (N = {})", tracking ? "tracking" : "consensus",
                                 tracking ? "1 agent" : "2 agents", graph.num_nodes()));
  }
}

// Refuses a graph without the structure consensus needs; the exact Laplacian then has lambda_2 = 0.
void CheckConnected(const Graph& graph) {
  if (std::string why = DisconnectedReason(graph); !why.empty()) throw InputError(why);
}

}  // namespace

std::string DisconnectedReason(const Graph& graph) {
  const std::vector<Index> sizes = graph.ComponentSizes();
  if (sizes.size() == 1) return "";
  if (!graph.directed()) {
    return fmt::format(
        "graph is disconnected (lambda_2 = 0): consensus is impossible; components: {} (sizes {})",
        sizes.size(), JoinSizes(sizes));
  }
  return fmt::format(
      "graph is disconnected (lambda_2 = 0): consensus is impossible; components: {} root groups "
      "(sizes {}) that hear no agent outside themselves, so no agent's information reaches all "
      "others (no spanning tree)",
      sizes.size(), JoinSizes(sizes));
}

namespace {

void CheckNumericallyConnected(double lambda_2, double lambda_max,
                               const LaplacianSpectrumOptions& options, const char* what) {
  if (!(lambda_2 > options.disconnected_tolerance * lambda_max)) {
    throw NumericalError(fmt::format(
        "graph is numerically disconnected ({} = {:.6g}, lambda_max = {:.6g}, ratio below "
        "disconnected_tolerance = {:.3g}): consensus is impossible in practice; components: 1 "
        "joined "
        "by negligible weights",
        what, lambda_2, lambda_max, options.disconnected_tolerance));
  }
}

Eigen::VectorXcd SortedByRealPart(Eigen::VectorXcd values) {
  std::sort(values.data(), values.data() + values.size(),
            [](const std::complex<double>& a, const std::complex<double>& b) {
              return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
            });
  return values;
}

void SymmetricSpectrum(const Graph& graph, const LaplacianSpectrumOptions& options,
                       LaplacianSpectrum& s) {
  const Index n = graph.num_nodes();
  if (n <= options.dense_max_nodes || n < 3) {  // deflated Lanczos needs a 2-d complement of 1
    s.method = SpectrumMethod::kDenseSymmetric;
    const Eigen::MatrixXd laplacian(graph.Laplacian());
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(laplacian, Eigen::EigenvaluesOnly);
    if (eig.info() != Eigen::Success)
      throw NumericalError("dense symmetric eigensolver failed on the Laplacian");
    s.eigenvalues = eig.eigenvalues().cast<std::complex<double>>();
    s.lambda_2 = eig.eigenvalues()[1];
    s.lambda_max = eig.eigenvalues()[n - 1];
  } else {
    s.method = SpectrumMethod::kLanczos;
    // Expanders (small worlds, random graphs) first, by plain Lanczos on a short budget: their ends
    // are well separated, and the ordering that decides a sparse factor too expensive for them
    // costs more than the Lanczos run (AMD/METIS on a large small world).
    LanczosOptions quick;
    quick.tolerance = options.lanczos_tolerance;
    quick.max_iterations = std::min<Index>(kQuickLanczosIterations, options.lanczos_max_iterations);
    quick.deflate_constant = true;
    const LanczosSummary expander = LanczosExtremeEigenvalues(LaplacianOperator(graph), quick);
    s.lanczos_operations += expander.iterations;
    if (expander.termination() == Termination::kSuccess) {
      s.lambda_2 = expander.smallest;
      s.lambda_max = expander.largest;
    } else {
      // Otherwise lambda_2 by shift-invert when the sparse factor is cheap, exact to rounding in a
      // few dozen steps; lambda_max (well separated for every graph) and the rest by plain Lanczos.
      const double lambda_2 =
          SmallestByShiftInvert(graph.Laplacian(), true, options, "lambda_2", &s.lanczos_operations);
      const bool shift_invert = std::isfinite(lambda_2);
      LanczosSummary lanczos;
      if (shift_invert) {
        // lambda_max only: the top of a ring lattice's spectrum is clustered too, so a Ritz value whose
        // residual bound is within 1e-4 of it (the eigenvalue is then that close) is taken as it is;
        // lambda_max only scales the disconnection test and the report. So is one that Gershgorin's
        // bound meets within 1e-4: the largest Ritz value is at most lambda_max, and lambda_max at
        // most 2 max_i d_i (a ring's top cluster, 4 - O(1/N^2), stalls the residual at 1e-2 on
        // 3,000 agents, where the bound is 4).
        LanczosOptions top;
        top.tolerance = options.lanczos_tolerance;
        top.max_iterations = options.lanczos_max_iterations;
        top.deflate_constant = true;
        top.want_smallest = false;
        lanczos = LanczosExtremeEigenvalues(LaplacianOperator(graph), top);
        const double gershgorin = 2 * graph.InDegrees().maxCoeff();
        if (lanczos.termination() != Termination::kSuccess && !(lanczos.largest_residual <= 1e-4 * lanczos.largest) &&
            !(gershgorin - lanczos.largest <= 1e-4 * gershgorin)) {
          throw NumericalError(fmt::format("{} (for lambda_max): the spectrum is too clustered at this end for Lanczos on {} agents",
                                           lanczos.message, n));
        }
      } else {
        lanczos = RunLanczos(LaplacianOperator(graph), true, options, "lambda_2 and lambda_max");
      }
      s.lambda_2 = shift_invert ? lambda_2 : lanczos.smallest;
      s.lambda_max = lanczos.largest;
      s.lanczos_operations += lanczos.iterations;
    }
  }
  // A Ritz value is at most lambda_max in exact arithmetic; rounding can put it an ulp above
  // Gershgorin's bound 2 max_i d_i, which holds for the matrix itself (a ring's 4 read 4 + 9e-16).
  if (s.method == SpectrumMethod::kLanczos) s.lambda_max = std::min(s.lambda_max, 2 * graph.InDegrees().maxCoeff());
  CheckNumericallyConnected(s.lambda_2, s.lambda_max, options, "lambda_2");
  s.beta = s.lambda_2;
  s.r = Eigen::VectorXd::Constant(n, 1.0 / static_cast<double>(n));
  s.r_norm = s.r.norm();
  s.sing_T = 1;  // T orthogonal (spectral theorem)
  s.sing_T_inv = 1;
}

void DirectedSpectrum(const Graph& graph, const LaplacianSpectrumOptions& options,
                      LaplacianSpectrum& s) {
  const Index n = graph.num_nodes();
  if (n > options.directed_max_nodes) {
    throw InputError(
        fmt::format("directed graph with N = {} agents: eta_0 (eq. 17) needs the full N x N "
                    "eigenvector matrix T, "
                    "computed densely only up to directed_max_nodes = {}",
                    n, options.directed_max_nodes));
  }
  s.method = SpectrumMethod::kDenseGeneral;
  const Eigen::MatrixXd laplacian(graph.Laplacian());
  const Eigen::EigenSolver<Eigen::MatrixXd> eig(laplacian, true);
  if (eig.info() != Eigen::Success)
    throw NumericalError("dense eigensolver failed on the directed Laplacian");
  const Eigen::VectorXcd lambda = eig.eigenvalues();
  Eigen::MatrixXcd t = eig.eigenvectors();
  for (Index j = 0; j < n; ++j) t.col(j).normalize();

  Index zero = 0;
  lambda.cwiseAbs().minCoeff(&zero);
  s.lambda_max = lambda.cwiseAbs().maxCoeff();
  double smallest_nonzero = std::numeric_limits<double>::infinity();
  s.beta = std::numeric_limits<double>::infinity();
  for (Index i = 0; i < n; ++i) {
    if (i == zero) continue;
    smallest_nonzero = std::min(smallest_nonzero, std::abs(lambda[i]));
    s.beta = std::min(s.beta, lambda[i].real());
  }
  CheckNumericallyConnected(smallest_nonzero, s.lambda_max, options, "smallest nonzero |lambda|");
  s.lambda_2 = s.beta;
  s.eigenvalues = SortedByRealPart(lambda);

  const Eigen::BDCSVD<Eigen::MatrixXcd> svd(t);
  const Eigen::VectorXd sigma = svd.singularValues();
  const double condition =
      sigma[n - 1] > 0 ? sigma[0] / sigma[n - 1] : std::numeric_limits<double>::infinity();
  if (!(condition <= options.max_eigenvector_condition)) {
    throw NumericalError(fmt::format(
        "the directed Laplacian is not diagonalizable (numerically defective: the unit-column "
        "eigenvector matrix T has cond(T) = {:.3g} > max_eigenvector_condition = {:.3g}), so the "
        "diagonal J and T of eqs. (17)-(18) do not exist; eta_0 cannot be computed",
        condition, options.max_eigenvector_condition));
  }
  s.sing_T = sigma[0];
  s.sing_T_inv = 1.0 / sigma[n - 1];

  // Row `zero` of T^-1 is the left eigenvector of eigenvalue 0: solve T^T y = e_zero.
  const Eigen::PartialPivLU<Eigen::MatrixXcd> lu(t);
  const Eigen::VectorXcd e = Eigen::VectorXcd::Unit(n, zero);
  Eigen::VectorXcd y = lu.transpose().solve(e);
  y /= y.sum();
  if (!(y.imag().norm() <= 1e-8 * y.real().norm())) {
    throw NumericalError(fmt::format(
        "left eigenvector of eigenvalue 0 is not real (|Im r| = {:.3g})", y.imag().norm()));
  }
  s.r = y.real();
  s.r_norm = s.r.norm();
}

void CheckPinning(const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning) {
  const Index n = graph.num_nodes();
  if (pinning.size() != n) {
    throw InputError(
        fmt::format("leader pinning vector a_0 has {} entries for {} agents", pinning.size(), n));
  }
  std::vector<Index> pinned;
  for (Index i = 0; i < n; ++i) {
    if (!std::isfinite(pinning[i]) || pinning[i] < 0) {
      throw InputError(
          fmt::format("leader pinning a_0[{}] = {} must be finite and >= 0", i, pinning[i]));
    }
    if (pinning[i] > 0) pinned.push_back(i);
  }
  if (pinned.empty()) {
    throw InputError(
        "leader pinning vector a_0 is all zeros: the leader reaches no agent, tracking is "
        "impossible");
  }
  const Index reached = graph.NumReachedFrom(pinned);
  if (reached < n) {
    throw InputError(fmt::format(
        "the leader's information reaches only {} of {} agents (pinned agents: {}, first {}): "
        "tracking is impossible",
        reached, n, pinned.size(), graph.NodeName(pinned.front())));
  }
}

// Fills the pinned fields; the pinning vector was checked.
void PinnedSpectrum(const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                    bool symmetric, const LaplacianSpectrumOptions& options, LaplacianSpectrum& s) {
  const Index n = graph.num_nodes();
  s.has_pinning = true;
  double scale = 0;
  if (symmetric && n > options.dense_max_nodes && n >= 2) {
    const Eigen::VectorXd a0 = pinning;
    Eigen::SparseMatrix<double> pinned = graph.Laplacian();
    for (Index i = 0; i < n; ++i) pinned.coeffRef(i, i) += a0[i];
    const double smallest = SmallestByShiftInvert(pinned, false, options, "the smallest eigenvalue of L + diag(a_0)",
                                                  &s.lanczos_operations);
    const LaplacianOperator op(graph, a0);
    if (std::isfinite(smallest)) {
      // The scale of the singularity test need not be an eigenvalue: Gershgorin's bound
      // max_i (2 d_i + a_0i) is within a factor 2 above lambda_max (which is at least every diagonal
      // entry d_i + a_0i), and Lanczos on the clustered top of a long path may not converge at all.
      s.pinned_min_eigenvalue = smallest;
      scale = op.GershgorinBound();
    } else {
      const LanczosSummary lanczos = RunLanczos(op, false, options, "the smallest eigenvalue of L + diag(a_0)", true);
      s.pinned_min_eigenvalue = lanczos.smallest;
      s.lanczos_operations += lanczos.iterations;
      scale = lanczos.largest;
    }
  } else {
    Eigen::MatrixXd m(graph.Laplacian());
    m.diagonal() += pinning;
    if (symmetric) {
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(m, Eigen::EigenvaluesOnly);
      if (eig.info() != Eigen::Success)
        throw NumericalError("dense symmetric eigensolver failed on L + diag(a_0)");
      s.pinned_eigenvalues = eig.eigenvalues().cast<std::complex<double>>();
    } else {
      const Eigen::EigenSolver<Eigen::MatrixXd> eig(m, false);
      if (eig.info() != Eigen::Success)
        throw NumericalError("dense eigensolver failed on L + diag(a_0)");
      s.pinned_eigenvalues = SortedByRealPart(eig.eigenvalues());
    }
    s.pinned_min_eigenvalue = s.pinned_eigenvalues[0].real();
    scale = s.pinned_eigenvalues.cwiseAbs().maxCoeff();
  }
  if (!(s.pinned_min_eigenvalue > options.disconnected_tolerance * scale)) {
    throw NumericalError(fmt::format(
        "L + diag(a_0) is numerically singular (smallest eigenvalue {:.6g}, scale {:.6g}): the "
        "leader's pull is negligible, tracking is impossible in practice",
        s.pinned_min_eigenvalue, scale));
  }
}

LaplacianSpectrum Compute(const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>* pinning,
                          const LaplacianSpectrumOptions& options) {
  CheckCommon(graph, options, pinning != nullptr);
  CheckConnected(graph);
  if (pinning) CheckPinning(graph, *pinning);
  LaplacianSpectrum s;
  s.num_nodes = graph.num_nodes();
  s.directed = graph.directed();
  s.symmetric = HasSymmetricAdjacency(graph);
  if (s.num_nodes == 1) {
    // One agent (tracking only): L = 0, no consensus quantities beyond the trivial ones.
    s.eigenvalues = Eigen::VectorXcd::Zero(1);
    s.r = Eigen::VectorXd::Ones(1);
    s.r_norm = s.sing_T = s.sing_T_inv = 1;
  } else if (s.symmetric) {
    SymmetricSpectrum(graph, options, s);
  } else {
    DirectedSpectrum(graph, options, s);
  }
  const double n = static_cast<double>(s.num_nodes);
  s.eta_0 = 2 * n * s.sing_T * s.sing_T_inv * s.r_norm;
  s.message = fmt::format(
      "{} graph, N = {}, {}: lambda_2 = {:.9g}, lambda_max = {:.9g}, beta = {:.9g}, eta_0 = {:.9g}",
      s.directed ? "directed" : "undirected", s.num_nodes, NameOf(s.method), s.lambda_2,
      s.lambda_max, s.beta, s.eta_0);
  if (pinning) {
    PinnedSpectrum(graph, *pinning, s.symmetric, options, s);
    s.message += fmt::format(", min eig(L + diag(a_0)) = {:.9g}", s.pinned_min_eigenvalue);
  }
  return s;
}

}  // namespace

bool LaplacianSpectrumOptions::IsValid(std::string* error) const {
  if (dense_max_nodes < 0)
    return Refuse(error, fmt::format("LaplacianSpectrumOptions::dense_max_nodes = {}: expected >= 0", dense_max_nodes));
  if (directed_max_nodes < 0)
    return Refuse(error, fmt::format("LaplacianSpectrumOptions::directed_max_nodes = {}: expected >= 0", directed_max_nodes));
  if (!(lanczos_tolerance > 0 && lanczos_tolerance < 1)) {
    return Refuse(error, fmt::format("LaplacianSpectrumOptions::lanczos_tolerance = {}: expected a number in (0, 1)", lanczos_tolerance));
  }
  if (lanczos_max_iterations < 1) {
    return Refuse(error, fmt::format("LaplacianSpectrumOptions::lanczos_max_iterations = {}: expected >= 1", lanczos_max_iterations));
  }
  if (!(disconnected_tolerance >= 0 && disconnected_tolerance < 1)) {
    return Refuse(error, 
        fmt::format("LaplacianSpectrumOptions::disconnected_tolerance = {}: expected a number in [0, 1)", disconnected_tolerance));
  }
  if (!(max_eigenvector_condition >= 1)) {
    return Refuse(error, 
        fmt::format("LaplacianSpectrumOptions::max_eigenvector_condition = {}: expected >= 1", max_eigenvector_condition));
  }
  return true;
}

LaplacianSpectrum ComputeLaplacianSpectrum(const Graph& graph,
                                           const LaplacianSpectrumOptions& options) {
  return Compute(graph, nullptr, options);
}

LaplacianSpectrum ComputeLaplacianSpectrum(const Graph& graph,
                                           const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                           const LaplacianSpectrumOptions& options) {
  return Compute(graph, &pinning, options);
}

double AlgebraicConnectivity(const Graph& graph, const LaplacianSpectrumOptions& options) {
  CheckCommon(graph, options, false);
  if (!HasSymmetricAdjacency(graph)) {
    throw InputError(
        "algebraic connectivity lambda_2 is defined for undirected graphs; this Laplacian is not "
        "symmetric");
  }
  CheckConnected(graph);
  LaplacianSpectrum s;
  SymmetricSpectrum(graph, options, s);
  return s.lambda_2;
}

double SmallestPinnedEigenvalue(const Graph& graph,
                                const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                const LaplacianSpectrumOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("LaplacianSpectrumOptions: " + error);
  CheckPinning(graph, pinning);
  const bool symmetric = HasSymmetricAdjacency(graph);
  if (!symmetric && graph.num_nodes() > options.directed_max_nodes) {
    throw InputError(
        fmt::format("directed graph with N = {} agents: eigenvalues of L + diag(a_0) are computed "
                    "densely only up to directed_max_nodes = {}",
                    graph.num_nodes(), options.directed_max_nodes));
  }
  LaplacianSpectrum s;
  PinnedSpectrum(graph, pinning, symmetric, options, s);
  return s.pinned_min_eigenvalue;
}

}  // namespace mfdc
