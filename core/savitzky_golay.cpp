#include "core/savitzky_golay.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <complex>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <vector>

#include "core/error.h"
#include "core/parallel_for.h"

// Eigen's FFT module (its own kissfft port, header-only, no FFTW).
#include <unsupported/Eigen/FFT>

namespace mfdc {

namespace {

// E(r, j) = d^q/ds^q P_j(s) at s = s[r], Legendre polynomials P_j, j = 0..order, from the
// three-term recurrence (j+1) P_{j+1} = (2j+1) s P_j - j P_{j-1} differentiated q times:
// (j+1) P_{j+1}^(q) = (2j+1) (s P_j^(q) + q P_j^(q-1)) - j P_{j-1}^(q).
Eigen::MatrixXd LegendreDerivatives(const Eigen::VectorXd& s, int order, int q) {
  const Eigen::Index rows = s.size();
  // level[k] holds the k-th derivative of every P_j; only levels 0..q are needed.
  std::vector<Eigen::MatrixXd> level(q + 1, Eigen::MatrixXd::Zero(rows, order + 1));
  for (int k = 0; k <= q; ++k) {
    Eigen::MatrixXd& P = level[k];
    if (k == 0) P.col(0).setOnes();
    if (order >= 1) {
      if (k == 0) P.col(1) = s;
      if (k == 1) P.col(1).setOnes();
    }
    for (int j = 1; j < order; ++j) {
      Eigen::ArrayXd next = (2.0 * j + 1.0) * s.array() * P.col(j).array() - j * P.col(j - 1).array();
      if (k > 0) next += (2.0 * j + 1.0) * k * level[k - 1].col(j).array();
      P.col(j + 1) = (next / (j + 1.0)).matrix();
    }
  }
  return level[q];
}

void CheckSpacing(double h) {
  if (!(std::isfinite(h) && h > 0.0)) {
    throw InputError(fmt::format("sample spacing h = {}: expected a positive finite number", h));
  }
}

// Outputs per register block of the interior kernel: 32 doubles are four AVX-512 (eight AVX2)
// accumulators, enough independent FMA chains to hide their latency.
constexpr Eigen::Index kBlock = 32;
using BlockArray = Eigen::Array<double, kBlock, 1>;
using BlockMap = Eigen::Map<const BlockArray, Eigen::Unaligned>;

// out[i] = a[0] x[i] + sum_{m=1..M} a[m] (x[i+m] + sign x[i-m]) for i in [begin, end): the
// centre row of a Savitzky-Golay filter is symmetric (even derivative, sign = +1) or antisymmetric
// (odd derivative, sign = -1), which halves the multiplications. Samples are the inner loop so that
// each tap is one vector operation over a block of outputs held in registers.
template <int kSign>
void CenterConvolution(const double* x, const Eigen::VectorXd& a, Eigen::Index begin, Eigen::Index end,
                       double* out) {
  const Eigen::Index M = a.size() - 1;
  Eigen::Index i = begin;
  for (; i + kBlock <= end; i += kBlock) {
    BlockArray acc = a[0] * BlockMap(x + i);
    for (Eigen::Index m = 1; m <= M; ++m) {
      if constexpr (kSign > 0) {
        acc += a[m] * (BlockMap(x + i + m) + BlockMap(x + i - m));
      } else {
        acc += a[m] * (BlockMap(x + i + m) - BlockMap(x + i - m));
      }
    }
    Eigen::Map<BlockArray, Eigen::Unaligned>(out + i) = acc;
  }
  const Eigen::Index rest = end - i;
  if (rest == 0) return;
  using Segment = Eigen::Map<const Eigen::ArrayXd>;
  Eigen::Map<Eigen::ArrayXd> acc(out + i, rest);
  acc = a[0] * Segment(x + i, rest);
  for (Eigen::Index m = 1; m <= M; ++m) {
    if constexpr (kSign > 0) {
      acc += a[m] * (Segment(x + i + m, rest) + Segment(x + i - m, rest));
    } else {
      acc += a[m] * (Segment(x + i + m, rest) - Segment(x + i - m, rest));
    }
  }
}

// From this half width on the interior is convolved by FFT: the direct kernel's cost grows with M
// (M + 1 multiply-adds per output), the FFT's with log M (about 2 FFTs of 8 W samples per 7 W
// outputs). Where they cross on this project's machines is in docs/performance.md.
constexpr Eigen::Index kFftHalfWidth = 512;

// The FFT length for `outputs` interior outputs of a half width M: a power of two of about 8
// windows (so that most of each block is output), no longer than all the outputs need.
Eigen::Index FftLength(Eigen::Index M, Eigen::Index outputs) {
  const Eigen::Index span = 2 * M + 1;
  Eigen::Index nfft = 1;
  while (nfft < 8 * span) nfft *= 2;
  while (nfft / 2 >= outputs + 2 * M && nfft / 2 >= span) nfft /= 2;
  return nfft;
}

// The same out[i] for i in [begin, end) as CenterConvolution, by overlap-save FFT: with the full
// centre row c_j = a[|j|] (times sign for j < 0), j = -M..M, out[i] = sum_j c_j x[i+j] is the
// linear convolution of x with h[r] = c_{M-r}, r = 0..2M, read at i + M. Each block of L = nfft - 2M
// outputs, from `begin` on, takes nfft consecutive samples; the circular convolution's first 2M
// values wrap and are dropped. A split of the outputs on multiples of L from the same origin gives
// the same blocks, hence the same bits. Rounding: about eps log2(nfft) times the size of the
// products, as for the direct sum.
template <int kSign>
void FftCenterConvolution(const double* x, const Eigen::VectorXd& a, Eigen::Index nfft, Eigen::Index begin,
                          Eigen::Index end, double* out) {
  using Complex = std::complex<double>;
  const Eigen::Index M = a.size() - 1;
  const Eigen::Index L = nfft - 2 * M;
  // One per thread: it keeps the twiddle factors of every size it has done.
  thread_local Eigen::FFT<double> fft(Eigen::FFT<double>::impl_type(), Eigen::FFT<double>::HalfSpectrum);
  std::vector<double> block(static_cast<size_t>(nfft), 0.0), result(static_cast<size_t>(nfft));
  std::vector<Complex> kernel(static_cast<size_t>(nfft / 2 + 1)), spectrum(kernel.size());
  for (Eigen::Index r = 0; r <= 2 * M; ++r) {
    const Eigen::Index j = M - r;
    block[static_cast<size_t>(r)] = j >= 0 ? a[j] : kSign * a[-j];
  }
  fft.fwd(kernel.data(), block.data(), nfft);
  for (Eigen::Index b = begin; b < end; b += L) {
    const Eigen::Index count = std::min(L, end - b);
    // Samples b - M .. b + count - 1 + M, zero beyond them (their outputs are not kept).
    const auto filled = std::copy(x + b - M, x + b + count + M, block.begin());
    std::fill(filled, block.end(), 0.0);
    fft.fwd(spectrum.data(), block.data(), nfft);
    // By components: std::complex's operator* checks for infinities on every product.
    for (size_t k = 0; k < spectrum.size(); ++k) {
      const double re = spectrum[k].real(), im = spectrum[k].imag();
      spectrum[k] = {re * kernel[k].real() - im * kernel[k].imag(), re * kernel[k].imag() + im * kernel[k].real()};
    }
    fft.inv(result.data(), spectrum.data(), nfft);
    std::copy(result.begin() + 2 * M, result.begin() + 2 * M + count, out + b);
  }
}

}  // namespace

struct SavitzkyGolayFilter::WeightsCache {
  std::once_flag built;
  Eigen::MatrixXd weights;
};

SavitzkyGolayFilter::SavitzkyGolayFilter(int window, int order, int derivative)
    : window_(window), order_(order), derivative_(derivative) {
  if (window < 3 || window % 2 == 0) {
    throw InputError(fmt::format("SavitzkyGolayFilter: window = {}: expected an odd number >= 3", window));
  }
  if (order < 0 || order >= window) {
    throw InputError(fmt::format("SavitzkyGolayFilter: order = {}: expected 0 <= order < window ({})", order, window));
  }
  if (derivative < 0 || derivative > order) {
    throw InputError(
        fmt::format("SavitzkyGolayFilter: derivative = {}: expected 0 <= derivative <= order ({})", derivative, order));
  }
  const int M = half_width();
  const int cols = order + 1;
  // The fit is done in the scaled abscissa s = n/M in [-1, 1] and in the Legendre basis rather than
  // in the monomials n^j of V: both span the polynomials of order N, so the least-squares projector
  // and hence the weights are the same, but the monomial Vandermonde on [-M, M] loses about
  // j*log10(M) digits in column j, and even on [-1, 1] the monomials grow nearly dependent with N.
  // s_k = (k - M) / M is exactly antisymmetric in floating point.
  const double half = M;
  const Eigen::VectorXd s = (Eigen::ArrayXd::LinSpaced(window, 0.0, 2.0 * half) - half) / half;
  // pinv(L) = R^{-1} Q^T from the thin QR factorization L = Q R (L has full column rank: window
  // distinct nodes and order < window).
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(LegendreDerivatives(s, order, 0));
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(window, cols);
  pinv_legendre_ = qr.matrixQR().topRows(cols).triangularView<Eigen::Upper>().solve(Q.transpose());
  // Row p+M of the weights: the d-th derivative in n (hence the factor M^{-d}) of the fitted
  // polynomial at s = p/M.
  legendre_derivatives_ = std::pow(half, -derivative) * LegendreDerivatives(s, order, derivative);
  center_weights_ = (legendre_derivatives_.row(M) * pinv_legendre_).transpose();
  // The centre row is exactly (anti)symmetric in exact arithmetic; imposing it on the rounded
  // weights lets the convolution fold the window in half, and makes odd derivatives ignore x[i].
  const double sign = derivative % 2 == 0 ? 1.0 : -1.0;
  const Eigen::VectorXd mirrored = center_weights_.reverse();
  center_weights_ = 0.5 * (center_weights_ + sign * mirrored);
  if (derivative % 2 == 1) center_weights_[M] = 0.0;
  weights_cache_ = std::make_shared<WeightsCache>();
}

const Eigen::MatrixXd& SavitzkyGolayFilter::weights() const {
  std::call_once(weights_cache_->built, [this] {
    Eigen::MatrixXd& W = weights_cache_->weights;
    W.noalias() = legendre_derivatives_ * pinv_legendre_;
    // Mirror symmetry W(2M-r, 2M-k) = (-1)^d W(r, k), imposed in place on the column pairs
    // (k, 2M-k), which are contiguous, so the rows agree with the centre row's symmetry.
    const int M = half_width();
    const double sign = derivative_ % 2 == 0 ? 1.0 : -1.0;
    for (int k = 0; k <= M; ++k) {
      const Eigen::VectorXd mean = 0.5 * (W.col(k) + sign * W.col(2 * M - k).reverse());
      W.col(k) = mean;
      W.col(2 * M - k) = sign * mean.reverse();
    }
    W.row(M) = center_weights_.transpose();
  });
  return weights_cache_->weights;
}

Eigen::VectorXd SavitzkyGolayFilter::Apply(const Eigen::Ref<const Eigen::VectorXd>& x, double h) const {
  Eigen::VectorXd out(x.size());
  Apply(x, h, out);
  return out;
}

void SavitzkyGolayFilter::Apply(const Eigen::Ref<const Eigen::VectorXd>& x, double h,
                                Eigen::Ref<Eigen::VectorXd> out) const {
  assert(out.size() == x.size());
  assert(out.data() + out.size() <= x.data() || x.data() + x.size() <= out.data());
  const Eigen::Index n = x.size();
  const Eigen::Index M = half_width();
  if (n < window_) {
    throw InputError(fmt::format("signal has {} samples, fewer than the Savitzky-Golay window ({}) needs",
                                 n, window_));
  }
  CheckSpacing(h);
  const double scale = std::pow(h, -derivative_);

  // Edges: the polynomial fitted to the first (last) full window, evaluated at the edge positions,
  // through its N+1 coefficients rather than the M x window edge rows of weights().
  const Eigen::VectorXd first_fit = scale * (pinv_legendre_ * x.head(window_));
  const Eigen::VectorXd last_fit = scale * (pinv_legendre_ * x.tail(window_));
  out.head(M).noalias() = legendre_derivatives_.topRows(M) * first_fit;
  out.tail(M).noalias() = legendre_derivatives_.bottomRows(M) * last_fit;

  // Interior, eq. (6): the folded centre row, a[m] = W(M, M+m) / h^d.
  const Eigen::VectorXd a = scale * center_weights_.tail(M + 1);
  const Eigen::Index begin = M, end = n - M;
  const bool by_fft = M >= kFftHalfWidth;
  const Eigen::Index nfft = by_fft ? FftLength(M, end - begin) : 0;
  const auto convolve = [&](Eigen::Index b, Eigen::Index e) {
    const bool even = derivative_ % 2 == 0;
    if (by_fft) {
      even ? FftCenterConvolution<+1>(x.data(), a, nfft, b, e, out.data())
           : FftCenterConvolution<-1>(x.data(), a, nfft, b, e, out.data());
    } else {
      even ? CenterConvolution<+1>(x.data(), a, b, e, out.data()) : CenterConvolution<-1>(x.data(), a, b, e, out.data());
    }
  };
  // Threads only pay off when each gets a few hundred microseconds of work.
  const Eigen::Index work = (end - begin) * (by_fft ? 64 : M + 1);
  const int threads = ThreadCount();
  constexpr Eigen::Index kWorkPerThread = Eigen::Index{1} << 23;
  const Eigen::Index chunks = std::min<Eigen::Index>(threads, std::max<Eigen::Index>(1, work / kWorkPerThread));
  if (chunks <= 1) {
    convolve(begin, end);
    return;
  }
  // Chunk boundaries on whole blocks (register blocks, or FFT blocks of the same origin), so that
  // only the last chunk has a ragged tail and every split gives the same bits.
  const Eigen::Index block = by_fft ? nfft - 2 * M : kBlock;
  const Eigen::Index blocks = (end - begin + block - 1) / block;
  parallel_for(0, chunks, [&](std::int64_t c) {
    const Eigen::Index b = begin + block * (blocks * c / chunks);
    const Eigen::Index e = std::min(end, begin + block * (blocks * (c + 1) / chunks));
    if (b < e) convolve(b, e);
  });
}

Eigen::VectorXd CentralDifference(const Eigen::Ref<const Eigen::VectorXd>& x, double h) {
  Eigen::VectorXd out(x.size());
  CentralDifference(x, h, out);
  return out;
}

void CentralDifference(const Eigen::Ref<const Eigen::VectorXd>& x, double h, Eigen::Ref<Eigen::VectorXd> out) {
  assert(out.size() == x.size());
  assert(out.data() + out.size() <= x.data() || x.data() + x.size() <= out.data());
  const Eigen::Index n = x.size();
  if (n < 3) {
    throw InputError(fmt::format("signal has {} samples, fewer than the 3 central differences need", n));
  }
  CheckSpacing(h);
  const double half_inv_h = 0.5 / h;
  out.segment(1, n - 2) = half_inv_h * (x.tail(n - 2) - x.head(n - 2));
  out[0] = half_inv_h * (-3.0 * x[0] + 4.0 * x[1] - x[2]);
  out[n - 1] = half_inv_h * (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]);
}

}  // namespace mfdc
