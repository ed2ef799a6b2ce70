#pragma once
// Distributed gain design for consensus (14) and leader tracking (19), Section III of the paper,
// and its verification on the networked closed loop.
//
// Protocol (docs/paper-map.md: the sign of (19) corrected), for agent i with linear model (A_i, B_i):
//   u_i = K_i [ sum_j a_ij (x_j - x_i) + g_i (x_ref - x_i) ]  (+ u_ff,i) (+ k_I z_i)
// with g_i = a_0i the leader pinning (tracking only) and x_ref = C^T x_0, the reference x_0 on
// the controlled variables C (those the input drives directly: x1 for B = [1 0]^T) and 0 on the
// others. Feedforward (from the learned model) shifts every agent to its own steady state x*_i
// with C x*_i = x_0 and uses deviations x - x*; integral action adds z_i with
//   dz_i/dt = sum_j a_ij C (x_j - x_i) + g_i (x_0 - C x_i).
//
// Designs:
//   riccati  K_i = c R^-1 B_i^T P_i, P_i from A_i^T P + P A_i - P B_i R^-1 B_i^T P + Q = 0
//            (Li, Duan, Chen & Huang 2010), c = coupling_factor / (2 lambda), lambda = lambda_2
//            (consensus) or the smallest eigenvalue of L + G (tracking). Per agent, or one P from
//            the mean of the A_i with `common_gain`. Margin: the largest eigenvalue over agents of
//            A_i^T P_i + P_i A_i - 2 c lambda P_i B_i B_i^T P_i, negative when the bound holds.
//   paper16  one P > 0 meeting (16) for every A_i with beta and eta_0 from the graph (the LMI of
//            docs/paper-map.md, SDP by DSDP), K = B^T P; margin: the largest eigenvalue of (16)'s left
//            side.
//   given    one gain for every agent (K given).
// Every design is then verified on the closed loop A_cl (VerifyClosedLoop).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "graphs/graph.h"

namespace mfdc {

enum class Protocol { kNone, kConsensus, kTracking };
enum class GainDesignMethod { kRiccati, kPaper16, kGiven };
template <>
struct EnumNames<Protocol> {
  static constexpr EnumName<Protocol> kTable[] = {
      {Protocol::kNone, "none"}, {Protocol::kConsensus, "consensus"}, {Protocol::kTracking, "tracking"}};
};
/// The designs a user chooses by name; kGiven is what giving the gains selects.
template <>
struct EnumNames<GainDesignMethod> {
  static constexpr EnumName<GainDesignMethod> kTable[] = {{GainDesignMethod::kRiccati, "riccati"},
                                                          {GainDesignMethod::kPaper16, "paper16"}};
};

/// A linear agent model dx/dt = A x + B u.
struct LinearAgent {
  Eigen::MatrixXd A, B;
};

struct ProtocolOptions {
  Protocol protocol = Protocol::kConsensus;
  std::vector<Eigen::Index> leaders = {0};  // agents that hear the reference (tracking)
  double reference = 1.0;                   // x_0 on the controlled variables
  bool feedforward = false;
  bool integral = false;
  /// Integral action is designed by LQI: each agent augmented with zeta_i, d zeta_i/dt = C e_i,
  /// gets the Riccati gain of ([A_i 0; C 0], [B_i; 0]) with Q = diag(q I, integral_weight I);
  /// the zeta block of that gain is k_I. 0 (the default): DesignVerifiedGains picks it from
  /// {1, 10, 100, 1000} by the largest verified decay rate of the closed loop (DesignGains then
  /// takes 100).
  double integral_weight = 0;
};

struct GainDesignOptions {
  GainDesignMethod method = GainDesignMethod::kRiccati;
  double q = 1.0, r = 1.0;       // Q = q I, R = r I
  double coupling_factor = 1.0;  // c = coupling_factor / (2 lambda), in (0, 1e6]; the bound is factor 1
  bool common_gain = false;
  Eigen::RowVectorXd given_gain;  // kGiven: K for every agent (1 x n; single input)
  bool IsValid(std::string* error) const;
};

struct ClosedLoopVerification {
  bool stable = false;
  double rightmost_real = 0;  // max Re(lambda(A_cl))
  double decay_rate = 0;      // -rightmost_real
  std::string method;         // "dense", "arnoldi" or "arnoldi-unconverged"
  std::string message;
  /// The eigenvalues found: all of them ("dense") or the verified Ritz values (Arnoldi), ordered
  /// by decreasing real part.
  Eigen::VectorXcd eigenvalues;
  /// True only when the check is conclusive and every eigenvalue lies left of the axis.
  bool verified_stable() const { return stable && method != "arnoldi-unconverged"; }
};

struct GainDesign {
  std::vector<Eigen::MatrixXd> K;  // per agent, k x n
  Eigen::VectorXd integral_gain;   // per agent k_I (integral action, one input), else empty
  double coupling = 1.0;           // c
  double lambda = 0;               // the graph eigenvalue the coupling is set against
  /// lambda_2 and lambda_max of L, from the spectrum the design computed (NaN when it computed none).
  double lambda_2 = std::numeric_limits<double>::quiet_NaN(), lambda_max = std::numeric_limits<double>::quiet_NaN();
  Eigen::VectorXd r;                // left eigenvector of L for eigenvalue 0, sum 1 (1/N without coupling)
  bool condition_met = false;      // the design's sufficient condition (and, after
                                   // DesignVerifiedGains, the verified stability of A_cl)
  double margin = 0;               // largest eigenvalue of the design condition's left side
  std::string message;
  /// DesignVerifiedGains: the closed loop on the design models, and each design tried.
  ClosedLoopVerification verification;
  std::vector<std::string> attempts;
};

/// Controlled variables of an input matrix: the states with a non-zero row in B.
std::vector<int> ControlledStates(const Eigen::Ref<const Eigen::MatrixXd>& B);

/// Designs the gains from the (learned) linear models. Throws InputError for an agent that is
/// not stabilizable (PBH test, naming the agent) or inconsistent sizes.
GainDesign DesignGains(const GainDesignOptions& options, const ProtocolOptions& protocol,
                       const Graph& graph, const Eigen::Ref<const Eigen::VectorXd>& pinning,
                       const std::vector<LinearAgent>& agents,
                       const std::vector<std::string>& names);

/// DesignGains, then the networked closed loop A_cl on the same models verified (VerifyClosedLoop).
/// The homogeneous-agent bound behind `riccati` (c >= 1 / (2 lambda)) does not hold for
/// heterogeneous agents: on long chains lambda is tiny, c huge, and the mismatch between the
/// agents' P_i, amplified by c, can destabilize the loop. For `riccati` this therefore tries, in
/// order, the requested form (P_i per agent, or common), the other form, then both with the
/// coupling factor divided by 10, 100, ... (down to 1e-4), and keeps the first design whose loop
/// is verified stable. When the check is dense (at most 3000 states, where a second check is
/// cheap) the other form at that coupling is verified too and its decay rate put in the message,
/// so that a user sees whether the other GainDesignOptions::common_gain would be faster. Every try
/// is recorded in `attempts`. `given` and `paper16` are verified as they are. condition_met is
/// true only when the loop is verified stable. `reject`, when given, is asked of every verified-stable try and
/// returns why it does not do (empty: it does); a rejected try counts as not verified. Throws
/// NumericalError naming the tries when none is.
using DesignCheck = std::function<std::string(const GainDesign&)>;
GainDesign DesignVerifiedGains(const GainDesignOptions& options, const ProtocolOptions& protocol, const Graph& graph,
                               const Eigen::Ref<const Eigen::VectorXd>& pinning, const std::vector<LinearAgent>& agents,
                               const std::vector<std::string>& names, const DesignCheck& reject = nullptr);

/// The Riccati design's parts for one agent (R = r I, Q = q I): P from
/// A^T P + P A - P B R^-1 B^T P + Q = 0 (InputError naming `name` when there is no stabilizing
/// solution), K = c R^-1 B^T P, and the margin: the largest eigenvalue of
/// A^T P + P A - 2 c lambda P B R^-1 B^T P (negative when the coupling bound holds).
Eigen::MatrixXd RiccatiSolution(const LinearAgent& agent, const GainDesignOptions& options, const std::string& name);
Eigen::MatrixXd RiccatiGain(const LinearAgent& agent, const Eigen::Ref<const Eigen::MatrixXd>& P,
                            const GainDesignOptions& options, double coupling);
double RiccatiMargin(const LinearAgent& agent, const Eigen::Ref<const Eigen::MatrixXd>& P, const GainDesignOptions& options,
                     double coupling, double lambda);
std::string RiccatiMessage(const GainDesignOptions& options, double coupling, double lambda);

/// Steady state of agent i holding C x = x_0 (feedforward): solves [A B; C 0] [x*; u*] = [0; x_0].
/// Throws NumericalError when the system has no unique steady state.
void SteadyState(const LinearAgent& agent, const std::vector<int>& controlled, double x0,
                 Eigen::VectorXd* x_star, Eigen::VectorXd* u_star);

/// The networked closed loop, states ordered agent by agent [x_1; z_1; x_2; z_2; ...]:
///   A_cl = blkdiag(A_i) - blkdiag(B_i K_i) ((L + G) kron I) (+ integrator blocks),
/// sparse, with the graph's pattern (no dense N x N).
Eigen::SparseMatrix<double> ClosedLoopMatrix(const Graph& graph,
                                             const Eigen::Ref<const Eigen::VectorXd>& pinning,
                                             const std::vector<LinearAgent>& agents,
                                             const GainDesign& design,
                                             const ProtocolOptions& protocol);

struct ArnoldiOptions {
  /// Ritz pairs reported (their residuals computed on the operator) and Krylov dimension of each
  /// round (ncv + 1 vectors of N n values are stored: at N = 1e6, n = 2, each is 16 MB). Defaults
  /// 4 and 20.
  Eigen::Index nev = 4, ncv = 20;
  /// Rounds (explicit restarts) before giving up, and the relative residual of the rightmost pair
  /// that counts as converged. Defaults 300, 1e-8.
  Eigen::Index max_restarts = 300;
  double tolerance = 1e-8;
  /// Closed loops of at most this many states get all their eigenvalues (dense, LAPACK dgeev,
  /// O(states^3)). Default 3000.
  Eigen::Index dense_max = 3000;
};

/// The rightmost eigenvalue of a closed loop given as the operator y = A x on dim states (a
/// stored matrix and the matrix-free network share this one path): all eigenvalues of the
/// assembled matrix below options.dense_max states, else Arnoldi with explicit restarts
/// (solvers/rightmost_arnoldi.h). A Ritz pair counts as an eigenvalue when its residual on the
/// operator is at most 1e-6 max(1, |lambda|). When the rightmost Ritz pair does not converge,
/// the method is "arnoldi-unconverged", `stable` is false only if a verified eigenvalue lies in
/// the right half plane, and the message says the check is inconclusive - unless a verified
/// eigenvalue lies right of the axis by more than its residual: that proves instability, and the
/// method is "arnoldi" with stable = false.
ClosedLoopVerification VerifyClosedLoopOperator(Eigen::Index dim, const std::function<void(const double* x, double* y)>& apply,
                                                const ArnoldiOptions& options);

/// VerifyClosedLoopOperator on a stored A_cl (Krylov dimension 30, `max_restarts` rounds,
/// tolerance 1e-8; products in parallel over rows).
ClosedLoopVerification VerifyClosedLoop(const Eigen::SparseMatrix<double>& A_cl,
                                        Eigen::Index dense_max = 3000, Eigen::Index max_restarts = 5000);

}  // namespace mfdc
