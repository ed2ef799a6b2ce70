#pragma once
// All eigenvalues of a dense real square matrix by LAPACK's dgeev (balancing, Hessenberg
// reduction, the shifted QR algorithm; no eigenvectors). The closed-loop check takes it for the
// networks small enough to assemble (graphs/consensus_design.h): on 2 cores it runs a 1,600 x
// 1,600 matrix in about 1 s and 2,400 x 2,400 in about 3 s, where Eigen's EigenSolver needs 13.5 s
// and 39 s.

#include <Eigen/Core>

namespace mfdc {

/// The n eigenvalues of A (n x n), in LAPACK's order (complex pairs adjacent, positive imaginary
/// part first). Throws InputError for a non-square A, NumericalError when the QR algorithm does
/// not converge (the LAPACK info code in the message).
Eigen::VectorXcd DenseEigenvalues(const Eigen::Ref<const Eigen::MatrixXd>& A);

}  // namespace mfdc
