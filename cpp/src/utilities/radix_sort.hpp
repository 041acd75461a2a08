// Internal: least-significant-digit radix sort of float64 keys, the sorting step of the CDF
// lookup tables (cdf_table.hpp). A double's bit pattern, with the sign bit flipped for
// positive values and every bit flipped for negative ones, orders as an unsigned 64-bit
// integer exactly as the doubles order under `<` (for finite values; −0.0 sorts before +0.0,
// which compare equal, so the sorted values are the same numbers std::sort gives).
//
// Six passes of 11-bit digits; a pass whose digit is the same for every key is skipped.
// radix_sort_values sorts a column whose values are all exactly float32 (as rigs stored in
// float32 are) as 32-bit keys instead: three passes over half the bytes.
// O(n) time, no comparisons, no branches on the data. The key sweep also tells whether every
// value is finite, which is how the fast transfer path validates its references.
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore::detail {

/// Reusable buffers of a radix sort, so repeated sorts of the same size do not allocate.
struct RadixScratch {
  std::vector<std::uint64_t> keys;
  std::vector<std::uint64_t> keys_tmp;
  std::vector<std::uint32_t> keys32;
  std::vector<std::int32_t> index;
  std::vector<std::int32_t> index_tmp;
};

/// Sorts the n values values[0], values[stride], …, values[(n−1)·stride] ascending and writes
/// them contiguously to out[0 … n−1]. Returns false if a value is inf or NaN (found in the
/// sweep that builds the keys, so a caller need not check its input beforehand); out then
/// holds the values in an unspecified order.
[[nodiscard]] bool radix_sort_values(const double* values, Index n, Index stride, double* out,
                       RadixScratch& scratch);

/// The same, but also returns the permutation: order[r] is the index (0 … n−1) of the value of
/// rank r. Stable: equal values keep their index order (as std::stable_sort would).
[[nodiscard]] bool radix_sort_order(const double* values, Index n, Index stride, double* out,
                      std::int32_t* order, RadixScratch& scratch);

}  // namespace blendcore::detail
