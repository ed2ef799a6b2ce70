#pragma once
// All eigenvalues of a dense real square matrix by LAPACK's dgeev (balancing, Hessenberg
// reduction, the shifted QR algorithm; no eigenvectors). The closed-loop check takes it for the
// networks small enough to assemble (graphs/consensus_design.h). On 2 cores a random 1,600 x 1,600
// matrix takes 3.0 s where Eigen's EigenSolver takes 14.0 s (BM_DenseEigenvalues).

#include <Eigen/Core>

namespace mfdc {

/// The n eigenvalues of A (n x n), in LAPACK's order (complex pairs adjacent, positive imaginary
/// part first). Throws InputError for a non-square A, NumericalError when the QR algorithm does
/// not converge (the LAPACK info code in the message).
Eigen::VectorXcd DenseEigenvalues(const Eigen::Ref<const Eigen::MatrixXd>& A);

}  // namespace mfdc
