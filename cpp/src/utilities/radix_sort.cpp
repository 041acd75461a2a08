#include "utilities/radix_sort.hpp"

#include <algorithm>
#include <array>
#include <cstring>

namespace blendcore::detail {

namespace {

constexpr int kDigitBits = 11;
constexpr int kPasses = 6;  // 6 · 11 = 66 ≥ 64 bits
constexpr std::uint64_t kBuckets = std::uint64_t(1) << kDigitBits;
constexpr std::uint64_t kSign = std::uint64_t(1) << 63;

// Keys: a negative value's bits all flipped (larger magnitude sorts first), a positive one's
// with the sign bit set.
inline double from_key(std::uint64_t key) {
  const std::uint64_t bits = (key & kSign) ? (key & ~kSign) : ~key;
  double v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

using Histograms = std::array<std::array<std::uint32_t, kBuckets>, kPasses>;

constexpr std::uint64_t kExponent = std::uint64_t(0x7ff) << 52;

/// Fills keys and the digit histograms of every pass in one sweep over the input; false if a
/// value is inf or NaN (exponent bits all ones).
bool build_keys(const double* values, Index n, Index stride, std::uint64_t* keys,
                Histograms& hist) {
  for (auto& h : hist) h.fill(0);
  bool non_finite = false;
  for (Index i = 0; i < n; ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, &values[i * stride], sizeof bits);
    non_finite |= (bits & kExponent) == kExponent;
    const std::uint64_t k = (bits & kSign) ? ~bits : (bits | kSign);
    keys[i] = k;
    for (int p = 0; p < kPasses; ++p) ++hist[p][(k >> (p * kDigitBits)) & (kBuckets - 1)];
  }
  return !non_finite;
}

/// Turns a histogram into exclusive prefix sums; false when every key has the same digit
/// (the pass would not move anything).
bool prefix_sums(std::array<std::uint32_t, kBuckets>& h, Index n) {
  std::uint32_t sum = 0;
  for (std::uint64_t b = 0; b < kBuckets; ++b) {
    const std::uint32_t c = h[b];
    if (static_cast<Index>(c) == n) return false;
    h[b] = sum;
    sum += c;
  }
  return true;
}

// Coordinates that are exactly float32 (rigs are usually stored as float32) sort as 32-bit
// keys: three 11-bit passes over half the bytes. The float32 → float64 conversion is exact
// and monotone, so the sorted doubles are the same.
constexpr std::uint32_t kSign32 = std::uint32_t(1) << 31;
constexpr int kPasses32 = 3;  // 3 · 11 = 33 ≥ 32 bits

constexpr std::uint32_t kExponent32 = std::uint32_t(0xff) << 23;

/// Sorts as 32-bit keys if every value is exactly a float32; false (nothing written to out)
/// otherwise. The exactness check is folded into the key-building sweep, and the last pass
/// writes the decoded doubles, so the data is swept 1 + (passes) times. `finite` is set to
/// whether every value is finite (a NaN is never exact, so only inf gets this far).
bool radix_sort_float32(const double* values, Index n, Index stride, double* out,
                        RadixScratch& scratch, bool& finite) {
  // Most columns that are not float32 show it in their first values: skip the full sweep.
  for (Index i = 0; i < std::min<Index>(n, 16); ++i) {
    const double v = values[i * stride];
    if (static_cast<double>(static_cast<float>(v)) != v) return false;
  }
  scratch.keys32.resize(static_cast<size_t>(2 * n));
  std::uint32_t* src = scratch.keys32.data();
  std::uint32_t* dst = src + n;
  std::array<std::array<std::uint32_t, kBuckets>, kPasses32> hist;
  for (auto& h : hist) h.fill(0);
  bool exact = true, non_finite = false;
  for (Index i = 0; i < n; ++i) {
    const double v = values[i * stride];
    const float f = static_cast<float>(v);
    exact &= static_cast<double>(f) == v;
    std::uint32_t bits;
    std::memcpy(&bits, &f, sizeof bits);
    non_finite |= (bits & kExponent32) == kExponent32;
    const std::uint32_t k = (bits & kSign32) ? ~bits : (bits | kSign32);
    src[i] = k;
    for (int p = 0; p < kPasses32; ++p) ++hist[p][(k >> (p * kDigitBits)) & (kBuckets - 1)];
  }
  if (!exact) return false;
  finite = !non_finite;
  auto decode = [](std::uint32_t k) {
    const std::uint32_t bits = (k & kSign32) ? (k & ~kSign32) : ~k;
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return static_cast<double>(f);
  };
  int last = -1;
  bool moves[kPasses32];
  for (int p = 0; p < kPasses32; ++p) {
    moves[p] = prefix_sums(hist[p], n);
    if (moves[p]) last = p;
  }
  if (last < 0) {  // all keys equal
    for (Index i = 0; i < n; ++i) out[i] = decode(src[i]);
    return true;
  }
  for (int p = 0; p <= last; ++p) {
    if (!moves[p]) continue;
    const int shift = p * kDigitBits;
    std::uint32_t* offset = hist[p].data();
    if (p == last) {
      for (Index i = 0; i < n; ++i) {
        const std::uint32_t k = src[i];
        out[offset[(k >> shift) & (kBuckets - 1)]++] = decode(k);
      }
    } else {
      for (Index i = 0; i < n; ++i) {
        const std::uint32_t k = src[i];
        dst[offset[(k >> shift) & (kBuckets - 1)]++] = k;
      }
      std::swap(src, dst);
    }
  }
  return true;
}

}  // namespace

bool radix_sort_values(const double* values, Index n, Index stride, double* out,
                       RadixScratch& scratch) {
  if (n <= 0) return true;
  bool finite = true;
  if (radix_sort_float32(values, n, stride, out, scratch, finite)) return finite;
  scratch.keys.resize(static_cast<size_t>(n));
  scratch.keys_tmp.resize(static_cast<size_t>(n));
  std::uint64_t* src = scratch.keys.data();
  std::uint64_t* dst = scratch.keys_tmp.data();
  Histograms hist;
  finite = build_keys(values, n, stride, src, hist);
  for (int p = 0; p < kPasses; ++p) {
    if (!prefix_sums(hist[p], n)) continue;
    const int shift = p * kDigitBits;
    std::uint32_t* offset = hist[p].data();
    for (Index i = 0; i < n; ++i) {
      const std::uint64_t k = src[i];
      dst[offset[(k >> shift) & (kBuckets - 1)]++] = k;
    }
    std::swap(src, dst);
  }
  for (Index i = 0; i < n; ++i) out[i] = from_key(src[i]);
  return finite;
}

bool radix_sort_order(const double* values, Index n, Index stride, double* out,
                      std::int32_t* order, RadixScratch& scratch) {
  if (n <= 0) return true;
  scratch.keys.resize(static_cast<size_t>(n));
  scratch.keys_tmp.resize(static_cast<size_t>(n));
  scratch.index.resize(static_cast<size_t>(n));
  scratch.index_tmp.resize(static_cast<size_t>(n));
  std::uint64_t* src = scratch.keys.data();
  std::uint64_t* dst = scratch.keys_tmp.data();
  std::int32_t* isrc = scratch.index.data();
  std::int32_t* idst = scratch.index_tmp.data();
  Histograms hist;
  const bool finite = build_keys(values, n, stride, src, hist);
  for (Index i = 0; i < n; ++i) isrc[i] = static_cast<std::int32_t>(i);
  for (int p = 0; p < kPasses; ++p) {
    if (!prefix_sums(hist[p], n)) continue;
    const int shift = p * kDigitBits;
    std::uint32_t* offset = hist[p].data();
    for (Index i = 0; i < n; ++i) {
      const std::uint64_t k = src[i];
      const std::uint32_t at = offset[(k >> shift) & (kBuckets - 1)]++;
      dst[at] = k;
      idst[at] = isrc[i];
    }
    std::swap(src, dst);
    std::swap(isrc, idst);
  }
  for (Index i = 0; i < n; ++i) {
    out[i] = from_key(src[i]);
    order[i] = isrc[i];
  }
  return finite;
}

}  // namespace blendcore::detail
