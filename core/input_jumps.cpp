#include "core/input_jumps.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace mfdc {

std::vector<Eigen::Index> FindInputJumps(const Eigen::Ref<const Eigen::MatrixXd>& U, double ratio) {
  Eigen::VectorXd floors(U.cols());
  for (Eigen::Index c = 0; c < U.cols(); ++c) floors[c] = InputJumpFloor(U.rows() > 0 ? U.col(c).cwiseAbs().maxCoeff() : 0.0);
  InputJumpDetector detector(std::move(floors), ratio);
  std::vector<Eigen::Index> jumps;
  detector.Append(U, &jumps);
  detector.Finish(&jumps);
  return jumps;
}

InputJumpDetector::InputJumpDetector(Eigen::VectorXd floors, double ratio)
    : floors_(std::move(floors)), ratio_(ratio), window_(0, floors_.size()) {}

void InputJumpDetector::Append(const Eigen::Ref<const Eigen::MatrixXd>& U, std::vector<Eigen::Index>* jumps) {
  assert(!finished_ && U.cols() == floors_.size());
  if (U.rows() == 0) return;
  // The decision at j reads samples j-3 .. j+2; keep what the next decisions need.
  const Eigen::Index keep_from = std::max<Eigen::Index>(0, decided_ - 3);
  const Eigen::Index kept = samples_ - std::max(keep_from, window_begin_);
  Eigen::MatrixXd next(kept + U.rows(), U.cols());
  next.topRows(kept) = window_.bottomRows(kept);
  next.bottomRows(U.rows()) = U;
  window_.swap(next);
  window_begin_ = samples_ - kept;
  samples_ += U.rows();
  Decide(samples_ - 2, jumps);
}

void InputJumpDetector::Finish(std::vector<Eigen::Index>* jumps) {
  if (finished_) return;
  Decide(samples_, jumps);
  finished_ = true;
}

// Increments beyond the data count as 0, as FindInputJumps does at the ends of the data.
void InputJumpDetector::Decide(Eigen::Index until, std::vector<Eigen::Index>* jumps) {
  const Eigen::Index m = samples_;
  for (Eigen::Index j = decided_; j < until; ++j) {
    bool jump = false;
    for (Eigen::Index c = 0; c < window_.cols() && !jump; ++c) {
      const auto inc = [&](Eigen::Index i) {
        return (i >= 1 && i < m) ? std::abs(window_(i - window_begin_, c) - window_(i - 1 - window_begin_, c)) : 0.0;
      };
      const double d = inc(j);
      if (d <= floors_[c]) continue;
      const double neighbours = std::max({inc(j - 2), inc(j - 1), inc(j + 1), inc(j + 2)});
      if (d > ratio_ * neighbours) jump = true;
    }
    if (jump) jumps->push_back(j);
  }
  decided_ = std::max(decided_, until);
}

}  // namespace mfdc
