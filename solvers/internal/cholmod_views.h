#pragma once
// CHOLMOD's workspace and zero-copy views of Eigen data, for the layers' own .cpp files (not
// installed: SuiteSparse types stay out of the public headers).

#include <cholmod.h>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace mfdc::internal {

/// cholmod_common started and finished with the object's life.
struct Cholmod {
  cholmod_common cc;
  Cholmod() { cholmod_l_start(&cc); }
  ~Cholmod() { cholmod_l_finish(&cc); }
  Cholmod(const Cholmod&) = delete;
  Cholmod& operator=(const Cholmod&) = delete;
};

/// A cholmod_sparse view of a compressed-column copy of A with 64-bit indices. `stype`: 0
/// unsymmetric, -1 symmetric with the lower triangle stored (pass A's lower triangle then).
struct CholmodSparseView {
  Eigen::SparseMatrix<double, Eigen::ColMajor, SuiteSparse_long> owned;
  cholmod_sparse view{};
  explicit CholmodSparseView(const Eigen::SparseMatrix<double>& A, int stype = 0) : owned(A) {
    owned.makeCompressed();
    view.nrow = static_cast<size_t>(owned.rows());
    view.ncol = static_cast<size_t>(owned.cols());
    view.nzmax = static_cast<size_t>(owned.nonZeros());
    view.p = owned.outerIndexPtr();
    view.i = owned.innerIndexPtr();
    view.x = owned.valuePtr();
    view.stype = stype;
    view.itype = CHOLMOD_LONG;
    view.xtype = CHOLMOD_REAL;
    view.dtype = CHOLMOD_DOUBLE;
    view.sorted = 1;
    view.packed = 1;
  }
  CholmodSparseView(const CholmodSparseView&) = delete;
  CholmodSparseView& operator=(const CholmodSparseView&) = delete;
};

/// A cholmod_dense view (no copy) of a vector.
inline cholmod_dense CholmodDenseView(Eigen::VectorXd& v) {
  cholmod_dense d{};
  d.nrow = static_cast<size_t>(v.size());
  d.ncol = 1;
  d.nzmax = static_cast<size_t>(v.size());
  d.d = static_cast<size_t>(v.size());
  d.x = v.data();
  d.xtype = CHOLMOD_REAL;
  d.dtype = CHOLMOD_DOUBLE;
  return d;
}

}  // namespace mfdc::internal
