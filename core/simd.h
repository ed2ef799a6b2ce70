#pragma once
// Fixed-width vectors for the hand-vectorized kernels (graphs/internal/linear_network_kernels.h,
// core/integrators.h's stage ops): Vec<T, N> is N lanes of T with lane-wise arithmetic,
// comparisons giving integer lanes (-1 true, 0 false), v[l] for one lane, and the few operations
// the kernels need beyond that:
//   Shuffle<I...>(a, b)  lanes I... of the concatenation (a, b) (constant indices, 0 .. 2N - 1)
//   Convert<To>(v)       lane-wise conversion (int64 -> double) to a vector of as many lanes
//   Select(m, a, b)      lane l of a where m[l] != 0, of b elsewhere (also for scalars)
//   LoadWindow<V>(p)     a V of consecutive values from p (any alignment)
//   Permute(a, b, idx)   lane idx[l] of the concatenation (a, b), indices known at run time only
//   Prefetch(p)          a cache hint
// With GCC or clang these are the compilers' vector extensions (vector_size,
// __builtin_shufflevector, __builtin_convertvector), which lower to SIMD registers of the target's
// width. Elsewhere, or with MFDC_NO_VECTOR_EXTENSIONS defined, Vec is a plain array with loops:
// the same results lane by lane (a test compares the two on the near/far kernel), slower.
// The two live in different inline namespaces so that a translation unit built with the fallback
// (the test) does not share names with the library's vector code.

#include <cstdint>
#include <cstring>
#include <type_traits>

#if (defined(__GNUC__) || defined(__clang__)) && !defined(MFDC_NO_VECTOR_EXTENSIONS)
#define MFDC_VECTOR_EXTENSIONS 1
#define MFDC_SIMD_NAMESPACE vector_extensions
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#else
#define MFDC_VECTOR_EXTENSIONS 0
#define MFDC_SIMD_NAMESPACE portable
#endif

namespace mfdc::simd {
inline namespace MFDC_SIMD_NAMESPACE {

#if MFDC_VECTOR_EXTENSIONS

template <typename T, int N>
struct VecOf {
  typedef T type __attribute__((vector_size(sizeof(T) * N)));
};
template <typename T, int N>
using Vec = typename VecOf<T, N>::type;

template <typename V>
constexpr int kLanes = static_cast<int>(sizeof(V) / sizeof(std::remove_cvref_t<decltype(V{}[0])>));

template <int... I, typename V>
inline auto Shuffle(const V& a, const V& b) {
  return __builtin_shufflevector(a, b, I...);
}
template <typename To, typename V>
inline To Convert(const V& v) {
  return __builtin_convertvector(v, To);
}
template <typename M, typename V>
inline V Select(const M& mask, const V& a, const V& b) {
  return mask ? a : b;
}

#else

template <typename T, int N>
struct Vec {
  T lane[N];
  T& operator[](int l) { return lane[l]; }
  const T& operator[](int l) const { return lane[l]; }
};

template <typename V>
struct LanesOf;
template <typename T, int N>
struct LanesOf<Vec<T, N>> {
  static constexpr int value = N;
  using element = T;
};
template <typename V>
constexpr int kLanes = LanesOf<V>::value;

// Lane-wise operators: vector with vector, and vector with a scalar (broadcast), as the
// extensions define them.
#define MFDC_SIMD_BINARY(op)                                                                   \
  template <typename T, int N>                                                                 \
  inline Vec<T, N> operator op(const Vec<T, N>& a, const Vec<T, N>& b) {                       \
    Vec<T, N> r;                                                                               \
    for (int l = 0; l < N; ++l) r[l] = a[l] op b[l];                                           \
    return r;                                                                                  \
  }                                                                                            \
  template <typename T, int N, typename S, typename = std::enable_if_t<std::is_arithmetic_v<S>>> \
  inline Vec<T, N> operator op(const Vec<T, N>& a, S s) {                                      \
    Vec<T, N> r;                                                                               \
    for (int l = 0; l < N; ++l) r[l] = a[l] op static_cast<T>(s);                              \
    return r;                                                                                  \
  }                                                                                            \
  template <typename T, int N, typename S, typename = std::enable_if_t<std::is_arithmetic_v<S>>> \
  inline Vec<T, N> operator op(S s, const Vec<T, N>& b) {                                      \
    Vec<T, N> r;                                                                               \
    for (int l = 0; l < N; ++l) r[l] = static_cast<T>(s) op b[l];                              \
    return r;                                                                                  \
  }                                                                                            \
  template <typename T, int N, typename B>                                                     \
  inline Vec<T, N>& operator op##=(Vec<T, N>& a, const B& b) {                                 \
    return a = a op b;                                                                         \
  }
MFDC_SIMD_BINARY(+)
MFDC_SIMD_BINARY(-)
MFDC_SIMD_BINARY(*)
MFDC_SIMD_BINARY(/)
MFDC_SIMD_BINARY(&)
MFDC_SIMD_BINARY(|)
MFDC_SIMD_BINARY(>>)
MFDC_SIMD_BINARY(<<)
#undef MFDC_SIMD_BINARY

template <typename T, int N>
inline Vec<T, N> operator-(const Vec<T, N>& a) {
  Vec<T, N> r;
  for (int l = 0; l < N; ++l) r[l] = -a[l];
  return r;
}

// Comparisons: integer lanes of the element's width, -1 where true.
template <typename T>
using MaskLane = std::conditional_t<sizeof(T) == 8, std::int64_t, std::int32_t>;
#define MFDC_SIMD_COMPARE(op)                                                                  \
  template <typename T, int N>                                                                 \
  inline Vec<MaskLane<T>, N> operator op(const Vec<T, N>& a, const Vec<T, N>& b) {             \
    Vec<MaskLane<T>, N> r;                                                                     \
    for (int l = 0; l < N; ++l) r[l] = a[l] op b[l] ? -1 : 0;                                  \
    return r;                                                                                  \
  }                                                                                            \
  template <typename T, int N, typename S, typename = std::enable_if_t<std::is_arithmetic_v<S>>> \
  inline Vec<MaskLane<T>, N> operator op(const Vec<T, N>& a, S s) {                            \
    Vec<MaskLane<T>, N> r;                                                                     \
    for (int l = 0; l < N; ++l) r[l] = a[l] op static_cast<T>(s) ? -1 : 0;                     \
    return r;                                                                                  \
  }
MFDC_SIMD_COMPARE(<)
MFDC_SIMD_COMPARE(<=)
MFDC_SIMD_COMPARE(>)
MFDC_SIMD_COMPARE(>=)
MFDC_SIMD_COMPARE(==)
MFDC_SIMD_COMPARE(!=)
#undef MFDC_SIMD_COMPARE

template <int... I, typename T, int N>
inline Vec<T, static_cast<int>(sizeof...(I))> Shuffle(const Vec<T, N>& a, const Vec<T, N>& b) {
  constexpr int index[] = {I...};
  Vec<T, static_cast<int>(sizeof...(I))> r;
  for (int l = 0; l < static_cast<int>(sizeof...(I)); ++l) r[l] = index[l] < N ? a[index[l]] : b[index[l] - N];
  return r;
}
template <typename To, typename T, int N>
inline To Convert(const Vec<T, N>& v) {
  To r;
  for (int l = 0; l < N; ++l) r[l] = static_cast<std::remove_cvref_t<decltype(r[0])>>(v[l]);
  return r;
}
template <typename M, typename T, int N>
inline Vec<T, N> Select(const Vec<M, N>& mask, const Vec<T, N>& a, const Vec<T, N>& b) {
  Vec<T, N> r;
  for (int l = 0; l < N; ++l) r[l] = mask[l] != 0 ? a[l] : b[l];
  return r;
}
template <typename V>
inline V Select(bool mask, const V& a, const V& b) {
  return mask ? a : b;
}

#endif

/// Asks for the cache line at p ahead of its use (a hint: nothing where the compiler has no such
/// builtin).
inline void Prefetch(const void* p) {
#if defined(__GNUC__) || defined(__clang__)
  __builtin_prefetch(p);
#else
  (void)p;
#endif
}

/// A V of consecutive values from p (p needs no alignment).
template <typename V>
inline V LoadWindow(const void* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

using Double2 = Vec<double, 2>;
using Double4 = Vec<double, 4>;
using Double8 = Vec<double, 8>;
using Int64x8 = Vec<std::int64_t, 8>;
static_assert(sizeof(Double8) == 64 && sizeof(Int64x8) == 64 && sizeof(Double2) == 16);

/// Lane idx[l] of the concatenation (a, b) in lane l (idx[l] in 0 .. 15), for indices known at
/// run time only. AVX-512 has the instruction (vpermt2pd); elsewhere the two vectors go through
/// a stack array, lane by lane.
inline Double8 Permute(const Double8& a, const Double8& b, const Int64x8& idx) {
#if MFDC_VECTOR_EXTENSIONS && defined(__AVX512F__)
  return (Double8)_mm512_permutex2var_pd((__m512d)a, (__m512i)idx, (__m512d)b);
#else
  double both[16];
  std::memcpy(both, &a, sizeof a);
  std::memcpy(both + 8, &b, sizeof b);
  Double8 r;
  for (int l = 0; l < 8; ++l) r[l] = both[idx[l] & 15];
  return r;
#endif
}

}  // namespace MFDC_SIMD_NAMESPACE
}  // namespace mfdc::simd
