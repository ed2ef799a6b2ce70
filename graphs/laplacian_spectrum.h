#pragma once
// Spectral quantities of a communication graph's Laplacian that the consensus design of paper
// Section III needs (eqs. (16)-(18), docs/paper-map.md, "Control"), and those of L + diag(a_0) for the
// tracking protocol (19).
//
//   beta   = min Re(lambda) over the nonzero eigenvalues of L (eq. 16); undirected: lambda_2,
//            the algebraic connectivity.
//   r      = left eigenvector of L for eigenvalue 0, r^T L = 0, normalised so sum r = 1;
//            undirected: r = 1/N.
//   T      : T^-1 L T = J (eq. 18). With J diagonal (L diagonalizable) T holds the right
//            eigenvectors, each column scaled to unit 2-norm (this makes T orthogonal for
//            undirected graphs and, by van der Sluis, keeps cond(T) within sqrt(N) of the best
//            column scaling). A defective L (a true Jordan block) is refused.
//   eta_0  = 2 N sing(T) sing(T^-1) ||r||_2 (eq. 17), N the number of agents, sing() the largest
//            singular value; undirected: 2 sqrt(N).
//
// Methods. Undirected graphs (and directed ones whose adjacency is symmetric) use a dense
// symmetric eigensolver up to `dense_max_nodes` agents. Above it, lambda_2 comes from shift-invert
// Lanczos (1 / the largest eigenvalue of L^+ on the complement of the constant vector, L^+ applied
// through a CHOLMOD factor of the grounded Laplacian) when CHOLMOD's symbolic analysis predicts at
// most 2e9 flops for the factor: paths, rings and lattices, whose clustered small eigenvalues
// (lambda_3 / lambda_2 ~ 4, lambda_2 / lambda_max ~ 1e-6 at N = 3000) stall plain Lanczos. Other
// graphs - small worlds, random graphs: expanders without small vertex separators, whose factors
// fill in quadratically (Watts-Strogatz k = 6, p = 0.1 with AMD: 3.4 % of the dense triangle at
// N = 3e3, 1e4 and 3e4) - and lambda_max of every graph use one run of plain Lanczos
// (graphs/lanczos.h) on the matrix-free LaplacianOperator, deflated. L + diag(a_0) is treated the
// same way (shift-invert on the whole SPD matrix). Directed graphs
// need the full eigenvector matrix T, so they are dense only, up to `directed_max_nodes` agents.

#include <Eigen/Core>
#include <string>

#include "core/enum_names.h"
#include "graphs/graph.h"

namespace mfdc {

struct LaplacianSpectrumOptions {
  /// Symmetric Laplacians with at most this many agents use the dense eigensolver (all
  /// eigenvalues, O(N^3)); larger ones use Lanczos. Default 2000; 0 forces
  /// Lanczos.
  Eigen::Index dense_max_nodes = 2000;
  /// Largest directed (non-symmetric) graph accepted; its dense eigen decomposition with
  /// eigenvectors costs O(N^3). Default 2000.
  Eigen::Index directed_max_nodes = 2000;
  /// Relative accuracy asked of Lanczos for both ends of the spectrum (LanczosOptions::tolerance
  /// gives the exact test). Default 1e-10.
  double lanczos_tolerance = 1e-10;
  /// Maximum number of Lanczos steps (operator products) before NumericalError. Default 20000.
  Eigen::Index lanczos_max_iterations = 20000;
  /// A connected graph whose lambda_2 (directed: smallest nonzero |lambda|) is at most
  /// disconnected_tolerance * lambda_max is refused as numerically disconnected. Default 1e-10.
  double disconnected_tolerance = 1e-10;
  /// Directed graphs: the largest accepted cond(T) = sing(T) sing(T^-1); beyond it L is treated
  /// as defective (a Jordan block splits into eigenvalues eps^(1/m) apart whose eigenvectors are
  /// nearly parallel, giving cond(T) ~ 1e8 for m = 2). Default 1e6.
  double max_eigenvector_condition = 1e6;

  /// Returns false and fills *error (naming the option and its value) when an option is invalid.
  bool IsValid(std::string* error) const;
};

enum class SpectrumMethod {
  kDenseSymmetric,  // all eigenvalues of a symmetric Laplacian
  kDenseGeneral,    // eigenvalues and eigenvectors of a non-symmetric Laplacian
  kLanczos,         // extreme eigenvalues of a symmetric Laplacian, matrix-free
};
template <>
struct EnumNames<SpectrumMethod> {
  static constexpr EnumName<SpectrumMethod> kTable[] = {{SpectrumMethod::kDenseSymmetric, "dense symmetric"},
                                                        {SpectrumMethod::kDenseGeneral, "dense general"},
                                                        {SpectrumMethod::kLanczos, "Lanczos"}};
};

/// Spectral summary of L (and of L + diag(a_0) when a pinning vector was given).
struct LaplacianSpectrum {
  Eigen::Index num_nodes = 0;
  bool directed = false;   // the graph's flag
  bool symmetric = false;  // L = L^T (undirected, or directed with symmetric weights)
  SpectrumMethod method = SpectrumMethod::kDenseSymmetric;

  /// Symmetric: the algebraic connectivity, second-smallest eigenvalue. Directed: the smallest
  /// real part of a nonzero eigenvalue (= beta).
  double lambda_2 = 0;
  /// Symmetric: the largest eigenvalue. Directed: the largest |lambda|.
  double lambda_max = 0;
  /// Eq. (16): min Re(lambda) over the nonzero eigenvalues.
  double beta = 0;
  /// Left eigenvector of eigenvalue 0, sum r = 1 (length N), and ||r||_2.
  Eigen::VectorXd r;
  double r_norm = 0;
  /// Largest singular values of T and of T^-1 (so sing_T * sing_T_inv = cond_2(T)); 1 and 1 when
  /// L is symmetric.
  double sing_T = 1;
  double sing_T_inv = 1;
  /// Eq. (17): 2 N sing(T) sing(T^-1) ||r||_2.
  double eta_0 = 0;
  /// Dense methods: all eigenvalues of L, ordered by real part then imaginary part. Empty for
  /// Lanczos.
  Eigen::VectorXcd eigenvalues;

  /// Tracking (eq. 19), filled when a pinning vector was given.
  bool has_pinning = false;
  /// Smallest eigenvalue of L + diag(a_0) (directed: smallest real part); > 0 when every agent
  /// hears the leader, directly or through others.
  double pinned_min_eigenvalue = 0;
  /// Dense methods: all eigenvalues of L + diag(a_0), ordered as `eigenvalues`. Empty for Lanczos.
  Eigen::VectorXcd pinned_eigenvalues;

  /// Operator products the Lanczos runs took (0 for dense methods).
  Eigen::Index lanczos_operations = 0;
  /// One line: method, N, lambda_2, lambda_max, eta_0 (and the pinned eigenvalue).
  std::string message;
};

/// The consensus quantities of `graph`'s Laplacian. Refuses with InputError: fewer than 2 agents;
/// a graph that is disconnected (directed: has no spanning tree) - "graph is disconnected
/// (lambda_2 = 0): consensus is impossible; components: K (sizes ...)"; a directed graph with
/// more than directed_max_nodes agents; invalid options. Throws NumericalError: lambda_2 (or the
/// smallest nonzero |lambda|) numerically zero relative to lambda_max; a Laplacian that is not
/// diagonalizable (cond(T) above max_eigenvector_condition); Lanczos not converging.
LaplacianSpectrum ComputeLaplacianSpectrum(const Graph& graph,
                                           const LaplacianSpectrumOptions& options = {});

/// Same plus the tracking quantities for the leader pinning vector a_0 (length N, entries finite
/// and >= 0). Also refuses with InputError: a_0 all zeros (the leader reaches no one), of the
/// wrong length, negative or not finite; a leader whose information does not reach every agent.
LaplacianSpectrum ComputeLaplacianSpectrum(const Graph& graph,
                                           const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                           const LaplacianSpectrumOptions& options = {});

/// Why consensus is impossible on the graph by its structure alone, or "" when it is not: several
/// components (undirected), or several root groups that hear no agent outside themselves (directed:
/// no spanning tree). The first structural check of ComputeLaplacianSpectrum, for callers that
/// name the graph's source in the message.
std::string DisconnectedReason(const Graph& graph);

/// lambda_2 of an undirected graph (or a directed one with symmetric weights), with the checks
/// of ComputeLaplacianSpectrum; InputError for a non-symmetric Laplacian.
double AlgebraicConnectivity(const Graph& graph, const LaplacianSpectrumOptions& options = {});

/// Smallest eigenvalue (directed: smallest real part) of L + diag(a_0), the tracking quantity
/// alone: it needs no spanning-tree check of L nor its eigenvectors, so it also serves graphs
/// whose L is defective. Refuses `pinning` as ComputeLaplacianSpectrum does.
double SmallestPinnedEigenvalue(const Graph& graph,
                                const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                const LaplacianSpectrumOptions& options = {});

}  // namespace mfdc
