// Internal: compacting adjacency lists gathered bucket by bucket (the METIS graph of a
// sparsity pattern): each bucket's values are sorted, repeats dropped, and the buckets moved
// together in place.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore::detail {

/// values holds bucket i in [start[i], start[i+1]) for i < buckets. On return each bucket is
/// sorted and free of repeats, the buckets are contiguous, values is shrunk to their total,
/// and offsets[i+1] is where bucket i now ends (offsets[0] = 0; offsets has buckets + 1
/// entries of type Offset).
template <typename Value, typename Start, typename Offset>
void sort_unique_buckets(std::vector<Value>& values, const std::vector<Start>& start,
                         Index buckets, std::vector<Offset>& offsets) {
  offsets.assign(static_cast<size_t>(buckets + 1), Offset(0));
  size_t kept = 0;
  for (Index i = 0; i < buckets; ++i) {
    auto first = values.begin() + static_cast<std::ptrdiff_t>(start[static_cast<size_t>(i)]);
    auto last = values.begin() + static_cast<std::ptrdiff_t>(start[static_cast<size_t>(i + 1)]);
    std::sort(first, last);
    last = std::unique(first, last);
    for (auto it = first; it != last; ++it) values[kept++] = *it;
    offsets[static_cast<size_t>(i + 1)] = static_cast<Offset>(kept);
  }
  values.resize(kept);
}

}  // namespace blendcore::detail
