#include "linalg/triangular_solve.hpp"

#include <cstddef>
#include <thread>
#include <utility>

namespace blendcore::detail {

namespace {

// Which operation an entry point performs: the whole solve, or a list of forward / backward
// pieces. One kernel table per instruction set holds all three for every width.
struct Pieces {
  const ColumnRange* ranges;
  Index count;
  // For the row-block forward part only:
  const int* split = nullptr;
  int blocks = 1;
  int block = 0;
  const int* owner = nullptr;
  std::atomic<Index>* progress = nullptr;
};

/// Waits until another block's thread has reached range r: spins (the wait is usually a
/// few hundred nanoseconds), then yields so a descheduled producer can run.
inline void wait_for(const std::atomic<Index>& progress, Index r) {
  for (int spin = 0; progress.load(std::memory_order_acquire) < r;) {
    if (spin < 8192) {
#if defined(__x86_64__)
      __builtin_ia32_pause();
#endif
      ++spin;
    } else {
      std::this_thread::yield();
    }
  }
}

// The kernels are templates on the block width so the per-entry update is a fixed-length
// loop the compiler turns into straight vector code, and the running row (x_j) stays in
// registers. They are forced inline into the entry points below, which are compiled once per
// instruction set and chosen at run time: one portable binary, AVX-512 or AVX2 where the CPU
// has it. The whole sweeps and the pieces of a split solve use the same per-column code, so
// they round identically.

/// Forward step of column j over its entries [begin, end), then the 1/d_j scaling if asked.
/// The factor's arrays are passed as plain pointers (hoisted out of the loops by the
/// callers): read through the view struct inside the loop, they were reloaded per entry.
template <int W>
[[gnu::always_inline]] inline void forward_column(const int* __restrict inner,
                                                  const double* __restrict values,
                                                  const double* inv_diag, double* X, Index j,
                                                  int begin, int end, bool scale) {
  double* xj = X + j * W;
  double t[W];
  for (int c = 0; c < W; ++c) t[c] = xj[c];
  for (int p = begin; p < end; ++p) {
    const double v = values[p];
    double* xi = X + static_cast<Index>(inner[p]) * W;
    for (int c = 0; c < W; ++c) xi[c] -= t[c] * v;
  }
  if (scale) {
    const double s = inv_diag[j];
    for (int c = 0; c < W; ++c) xj[c] = s * t[c];
  }
}

/// Backward step of column j. Two running sums (even and odd entries of the column) halve
/// the chain of dependent multiply-adds; x_j = (x_j − Σ_even) − Σ_odd differs from the
/// one-sum order by rounding.
template <int W>
[[gnu::always_inline]] inline void backward_column(const int* __restrict outer,
                                                   const int* __restrict inner,
                                                   const double* __restrict values, double* X,
                                                   Index j) {
  double* xj = X + j * W;
  double t[W], u[W];
  for (int c = 0; c < W; ++c) {
    t[c] = xj[c];
    u[c] = 0.0;
  }
  int p = outer[j];
  const int end = outer[j + 1];
  for (; p + 1 < end; p += 2) {
    const double v0 = values[p];
    const double v1 = values[p + 1];
    const double* x0 = X + static_cast<Index>(inner[p]) * W;
    const double* x1 = X + static_cast<Index>(inner[p + 1]) * W;
    for (int c = 0; c < W; ++c) {
      t[c] -= v0 * x0[c];
      u[c] += v1 * x1[c];
    }
  }
  if (p < end) {
    const double v = values[p];
    const double* xi = X + static_cast<Index>(inner[p]) * W;
    for (int c = 0; c < W; ++c) t[c] -= v * xi[c];
  }
  for (int c = 0; c < W; ++c) xj[c] = t[c] - u[c];
}

template <int W>
[[gnu::always_inline]] inline void solve_whole(const LdltFactorView& f, double* X) {
  const int* outer = f.outer;
  const int* inner = f.inner;
  const double* values = f.values;
  const double* inv_diag = f.inv_diag;
  const Index n = f.n;
  for (Index j = 0; j < n; ++j) {
    forward_column<W>(inner, values, inv_diag, X, j, outer[j], outer[j + 1], true);
  }
  for (Index j = n - 1; j >= 0; --j) backward_column<W>(outer, inner, values, X, j);
}

template <int W>
[[gnu::always_inline]] inline void forward_pieces(const LdltFactorView& f, double* X,
                                                  const ColumnRange* r, Index count) {
  const int* inner = f.inner;
  const double* values = f.values;
  const double* inv_diag = f.inv_diag;
  for (Index k = 0; k < count; ++k) {
    forward_column<W>(inner, values, inv_diag, X, r[k].column, r[k].begin, r[k].end,
                      r[k].scale != 0);
  }
}

template <int W>
[[gnu::always_inline]] inline void backward_pieces(const LdltFactorView& f, double* X,
                                                   const ColumnRange* r, Index count) {
  const int* outer = f.outer;
  const int* inner = f.inner;
  const double* values = f.values;
  for (Index k = count - 1; k >= 0; --k) backward_column<W>(outer, inner, values, X, r[k].column);
}

/// Row block p.block of a forward part split by rows: for each range, publish x_j if this
/// block owns it, wait for another owner, then step(column, begin, end) over the block's
/// entries. The waiting is the same for every width; `step` is the width's column update.
template <typename Step>
[[gnu::always_inline]] inline void walk_block(const Pieces& p, Step&& step) {
  const int stride = p.blocks + 1;
  for (Index r = 0; r < p.count; ++r) {
    const int* split = p.split + r * stride + p.block;
    const int owner = p.owner[r];
    if (owner == p.block) {  // x_j is final: tell the blocks that wait for it
      p.progress[p.block].store(r, std::memory_order_release);
    }
    if (split[0] == split[1]) continue;
    if (owner >= 0 && owner != p.block) wait_for(p.progress[owner], r);
    step(p.ranges[r].column, split[0], split[1]);
  }
  p.progress[p.block].store(p.count, std::memory_order_release);
}

template <int W>
[[gnu::always_inline]] inline void forward_block(const LdltFactorView& f, double* X,
                                                 const Pieces& p) {
  const int* inner = f.inner;
  const double* values = f.values;
  walk_block(p, [&](int j, int begin, int end) {
    forward_column<W>(inner, values, f.inv_diag, X, j, begin, end, false);
  });
}

// Any width: the same loops with a run-time length (for widths without a template).
[[gnu::always_inline]] inline void forward_column_any(const LdltFactorView& f, double* X,
                                                      Index W, Index j, int begin, int end,
                                                      bool scale) {
  double* xj = X + j * W;
  for (int p = begin; p < end; ++p) {
    const double v = f.values[p];
    double* xi = X + static_cast<Index>(f.inner[p]) * W;
    for (Index c = 0; c < W; ++c) xi[c] -= xj[c] * v;
  }
  if (scale) {
    const double s = f.inv_diag[j];
    for (Index c = 0; c < W; ++c) xj[c] = s * xj[c];
  }
}
[[gnu::always_inline]] inline void backward_column_any(const LdltFactorView& f, double* X,
                                                       Index W, Index j) {
  double* xj = X + j * W;
  for (int p = f.outer[j]; p < f.outer[j + 1]; ++p) {
    const double v = f.values[p];
    const double* xi = X + static_cast<Index>(f.inner[p]) * W;
    for (Index c = 0; c < W; ++c) xj[c] -= v * xi[c];
  }
}

template <int W>
[[gnu::always_inline]] inline void run_whole(const LdltFactorView& f, double* X, Pieces) {
  solve_whole<W>(f, X);
}
template <int W>
[[gnu::always_inline]] inline void run_forward(const LdltFactorView& f, double* X, Pieces p) {
  forward_pieces<W>(f, X, p.ranges, p.count);
}
template <int W>
[[gnu::always_inline]] inline void run_backward(const LdltFactorView& f, double* X, Pieces p) {
  backward_pieces<W>(f, X, p.ranges, p.count);
}
template <int W>
[[gnu::always_inline]] inline void run_forward_block(const LdltFactorView& f, double* X,
                                                     Pieces p) {
  forward_block<W>(f, X, p);
}
[[gnu::always_inline]] inline void any_whole(const LdltFactorView& f, double* X, Index W, Pieces) {
  for (Index j = 0; j < f.n; ++j) forward_column_any(f, X, W, j, f.outer[j], f.outer[j + 1], true);
  for (Index j = f.n - 1; j >= 0; --j) backward_column_any(f, X, W, j);
}
[[gnu::always_inline]] inline void any_forward(const LdltFactorView& f, double* X, Index W,
                                               Pieces p) {
  for (Index k = 0; k < p.count; ++k) {
    const ColumnRange& r = p.ranges[k];
    forward_column_any(f, X, W, r.column, r.begin, r.end, r.scale != 0);
  }
}
[[gnu::always_inline]] inline void any_backward(const LdltFactorView& f, double* X, Index W,
                                                Pieces p) {
  for (Index k = p.count - 1; k >= 0; --k) backward_column_any(f, X, W, p.ranges[k].column);
}
[[gnu::always_inline]] inline void any_forward_block(const LdltFactorView& f, double* X,
                                                     Index W, Pieces p) {
  walk_block(p, [&](int j, int begin, int end) {
    forward_column_any(f, X, W, j, begin, end, false);
  });
}

// One copy of every entry point per instruction set, selected once at run time from the
// CPU's feature bits (not its model name, which virtual machines often hide).
#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
#define BLENDCORE_HAVE_ISA_VERSIONS 1
#define BLENDCORE_ISA_AVX512 __attribute__((target("avx512f,avx512vl,avx2,fma,bmi2")))
#define BLENDCORE_ISA_AVX2 __attribute__((target("avx2,fma,bmi2")))
#else
#define BLENDCORE_HAVE_ISA_VERSIONS 0
#endif

enum Operation { kWhole = 0, kForward = 1, kBackward = 2, kForwardBlock = 3, kOperations = 4 };
using Kernel = void (*)(const LdltFactorView&, double*, Pieces);
using AnyKernel = void (*)(const LdltFactorView&, double*, Index, Pieces);
constexpr int kWidths[] = {1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48};
constexpr int kWidthCount = sizeof(kWidths) / sizeof(kWidths[0]);

#define BLENDCORE_DEFINE_KERNELS(SUFFIX, ATTRIBUTE)                                            \
  template <int W>                                                                             \
  ATTRIBUTE void whole_##SUFFIX(const LdltFactorView& f, double* X, Pieces p) {                \
    run_whole<W>(f, X, p);                                                                     \
  }                                                                                            \
  template <int W>                                                                             \
  ATTRIBUTE void forward_##SUFFIX(const LdltFactorView& f, double* X, Pieces p) {              \
    run_forward<W>(f, X, p);                                                                   \
  }                                                                                            \
  template <int W>                                                                             \
  ATTRIBUTE void backward_##SUFFIX(const LdltFactorView& f, double* X, Pieces p) {             \
    run_backward<W>(f, X, p);                                                                  \
  }                                                                                            \
  ATTRIBUTE void any_whole_##SUFFIX(const LdltFactorView& f, double* X, Index W, Pieces p) {   \
    any_whole(f, X, W, p);                                                                     \
  }                                                                                            \
  ATTRIBUTE void any_forward_##SUFFIX(const LdltFactorView& f, double* X, Index W, Pieces p) { \
    any_forward(f, X, W, p);                                                                   \
  }                                                                                            \
  ATTRIBUTE void any_backward_##SUFFIX(const LdltFactorView& f, double* X, Index W,            \
                                       Pieces p) {                                             \
    any_backward(f, X, W, p);                                                                  \
  }                                                                                            \
  template <int W>                                                                             \
  ATTRIBUTE void forward_block_##SUFFIX(const LdltFactorView& f, double* X, Pieces p) {        \
    run_forward_block<W>(f, X, p);                                                             \
  }                                                                                            \
  ATTRIBUTE void any_forward_block_##SUFFIX(const LdltFactorView& f, double* X, Index W,       \
                                            Pieces p) {                                        \
    any_forward_block(f, X, W, p);                                                             \
  }                                                                                            \
  template <int W>                                                                             \
  struct Pick_##SUFFIX {                                                                       \
    static Kernel get(int op) {                                                                \
      switch (op) {                                                                            \
        case kWhole: return &whole_##SUFFIX<W>;                                                \
        case kForward: return &forward_##SUFFIX<W>;                                            \
        case kBackward: return &backward_##SUFFIX<W>;                                          \
        default: return &forward_block_##SUFFIX<W>;                                            \
      }                                                                                        \
    }                                                                                          \
  };                                                                                           \
  const AnyKernel any_##SUFFIX[kOperations] = {&any_whole_##SUFFIX, &any_forward_##SUFFIX,     \
                                               &any_backward_##SUFFIX,                         \
                                               &any_forward_block_##SUFFIX};

BLENDCORE_DEFINE_KERNELS(baseline, )
#if BLENDCORE_HAVE_ISA_VERSIONS
BLENDCORE_DEFINE_KERNELS(avx2, BLENDCORE_ISA_AVX2)
BLENDCORE_DEFINE_KERNELS(avx512, BLENDCORE_ISA_AVX512)
#endif
#undef BLENDCORE_DEFINE_KERNELS

struct KernelTable {
  Kernel fixed[kOperations][kWidthCount];
  const AnyKernel* any;
};

template <template <int> class Pick, std::size_t... I>
KernelTable make_table(const AnyKernel* any, std::index_sequence<I...>) {
  return KernelTable{{{Pick<kWidths[I]>::get(kWhole)...},
                      {Pick<kWidths[I]>::get(kForward)...},
                      {Pick<kWidths[I]>::get(kBackward)...},
                      {Pick<kWidths[I]>::get(kForwardBlock)...}},
                     any};
}

const KernelTable& kernels() {
  static const KernelTable table = [] {
    const auto widths = std::make_index_sequence<kWidthCount>{};
#if BLENDCORE_HAVE_ISA_VERSIONS
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
      return make_table<Pick_avx512>(any_avx512, widths);
    }
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
      return make_table<Pick_avx2>(any_avx2, widths);
    }
#endif
    return make_table<Pick_baseline>(any_baseline, widths);
  }();
  return table;
}

void dispatch(Operation op, const LdltFactorView& f, double* X, Index width, Pieces pieces) {
  const KernelTable& table = kernels();
  for (int k = 0; k < kWidthCount; ++k) {
    if (kWidths[k] == width) return table.fixed[op][k](f, X, pieces);
  }
  table.any[op](f, X, width, pieces);
}

}  // namespace

void ldlt_solve_block(const LdltFactorView& factor, double* X, Index width) {
  if (factor.n == 0 || width == 0) return;
  dispatch(kWhole, factor, X, width, Pieces{nullptr, 0});
}

void ldlt_forward_ranges(const LdltFactorView& factor, double* X, Index width,
                         const ColumnRange* ranges, Index count) {
  if (count == 0 || width == 0) return;
  dispatch(kForward, factor, X, width, Pieces{ranges, count});
}

void ldlt_backward_columns(const LdltFactorView& factor, double* X, Index width,
                           const ColumnRange* ranges, Index count) {
  if (count == 0 || width == 0) return;
  dispatch(kBackward, factor, X, width, Pieces{ranges, count});
}

void ldlt_forward_block(const LdltFactorView& factor, double* X, Index width,
                        const ColumnRange* ranges, Index count, const int* split, int blocks,
                        int block, const int* owner, std::atomic<Index>* progress) {
  if (width == 0) {
    progress[block].store(count, std::memory_order_release);
    return;
  }
  dispatch(kForwardBlock, factor, X, width,
           Pieces{ranges, count, split, blocks, block, owner, progress});
}

}  // namespace blendcore::detail
