#pragma once
// All eigenvalues of a dense real square matrix by LAPACK's dgeev (balancing, Hessenberg
// reduction, the shifted QR algorithm; no eigenvectors). The closed-loop check takes it for the
// networks small enough to assemble (graphs/consensus_design.h). LAPACK rather than Eigen's
// EigenSolver, which is much slower on matrices of that size (BM_DenseEigenvalues; figures in
// docs/performance.md).

#include <Eigen/Core>

namespace mfdc {

/// The n eigenvalues of A (n x n), in LAPACK's order (complex pairs adjacent, positive imaginary
/// part first). Throws InputError for a non-square A, NumericalError when the QR algorithm does
/// not converge (the LAPACK info code in the message).
Eigen::VectorXcd DenseEigenvalues(const Eigen::Ref<const Eigen::MatrixXd>& A);

}  // namespace mfdc
