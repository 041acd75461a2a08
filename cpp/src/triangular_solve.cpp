#include "triangular_solve.hpp"

#include <cstddef>
#include <utility>

namespace blendcore::detail {

namespace {

// The kernels are templates on the block width so the per-entry update is a fixed-length
// loop the compiler turns into straight vector code, and the running row (x_j) stays in
// registers. They are forced inline into the entry points below, which are compiled once per
// instruction set and chosen at run time: one portable binary, AVX-512 or AVX2 where the CPU
// has it.
template <int W>
[[gnu::always_inline]] inline void forward_and_diagonal(const LdltFactorView& f, double* X) {
  const int* outer = f.outer;
  const int* inner = f.inner;
  const double* values = f.values;
  for (Index j = 0; j < f.n; ++j) {
    double* xj = X + j * W;
    double t[W];
    for (int c = 0; c < W; ++c) t[c] = xj[c];
    for (int p = outer[j]; p < outer[j + 1]; ++p) {
      const double v = values[p];
      double* xi = X + static_cast<Index>(inner[p]) * W;
      for (int c = 0; c < W; ++c) xi[c] -= t[c] * v;
    }
    const double s = f.inv_diag[j];
    for (int c = 0; c < W; ++c) xj[c] = s * t[c];
  }
}

template <int W>
[[gnu::always_inline]] inline void backward(const LdltFactorView& f, double* X) {
  const int* outer = f.outer;
  const int* inner = f.inner;
  const double* values = f.values;
  // Two running sums (even and odd entries of the column) halve the chain of dependent
  // multiply-adds; x_j = (x_j − Σ_even) − Σ_odd differs from the one-sum order by rounding.
  for (Index j = f.n - 1; j >= 0; --j) {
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
}

// Any width: the same loops with a run-time length (for widths without a template).
[[gnu::always_inline]] inline void solve_any(const LdltFactorView& f, double* X, Index W) {
  for (Index j = 0; j < f.n; ++j) {
    double* xj = X + j * W;
    for (int p = f.outer[j]; p < f.outer[j + 1]; ++p) {
      const double v = f.values[p];
      double* xi = X + static_cast<Index>(f.inner[p]) * W;
      for (Index c = 0; c < W; ++c) xi[c] -= xj[c] * v;
    }
    const double s = f.inv_diag[j];
    for (Index c = 0; c < W; ++c) xj[c] = s * xj[c];
  }
  for (Index j = f.n - 1; j >= 0; --j) {
    double* xj = X + j * W;
    for (int p = f.outer[j]; p < f.outer[j + 1]; ++p) {
      const double v = f.values[p];
      const double* xi = X + static_cast<Index>(f.inner[p]) * W;
      for (Index c = 0; c < W; ++c) xj[c] -= v * xi[c];
    }
  }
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

using Kernel = void (*)(const LdltFactorView&, double*);
using AnyKernel = void (*)(const LdltFactorView&, double*, Index);
constexpr int kWidths[] = {1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48};
constexpr int kWidthCount = sizeof(kWidths) / sizeof(kWidths[0]);

template <int W>
void solve_fixed(const LdltFactorView& f, double* X) {
  forward_and_diagonal<W>(f, X);
  backward<W>(f, X);
}
void solve_generic(const LdltFactorView& f, double* X, Index W) { solve_any(f, X, W); }

#if BLENDCORE_HAVE_ISA_VERSIONS
template <int W>
BLENDCORE_ISA_AVX2 void solve_fixed_avx2(const LdltFactorView& f, double* X) {
  forward_and_diagonal<W>(f, X);
  backward<W>(f, X);
}
BLENDCORE_ISA_AVX2 void solve_generic_avx2(const LdltFactorView& f, double* X, Index W) {
  solve_any(f, X, W);
}
template <int W>
BLENDCORE_ISA_AVX512 void solve_fixed_avx512(const LdltFactorView& f, double* X) {
  forward_and_diagonal<W>(f, X);
  backward<W>(f, X);
}
BLENDCORE_ISA_AVX512 void solve_generic_avx512(const LdltFactorView& f, double* X, Index W) {
  solve_any(f, X, W);
}
#endif

struct KernelTable {
  Kernel fixed[kWidthCount];
  AnyKernel any;
};

template <template <int> class Pick, std::size_t... I>
KernelTable make_table(AnyKernel any, std::index_sequence<I...>) {
  return KernelTable{{Pick<kWidths[I]>::get()...}, any};
}
template <int W> struct PickDefault { static Kernel get() { return &solve_fixed<W>; } };
#if BLENDCORE_HAVE_ISA_VERSIONS
template <int W> struct PickAvx2 { static Kernel get() { return &solve_fixed_avx2<W>; } };
template <int W> struct PickAvx512 { static Kernel get() { return &solve_fixed_avx512<W>; } };
#endif

const KernelTable& kernels() {
  static const KernelTable table = [] {
    const auto widths = std::make_index_sequence<kWidthCount>{};
#if BLENDCORE_HAVE_ISA_VERSIONS
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
      return make_table<PickAvx512>(&solve_generic_avx512, widths);
    }
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
      return make_table<PickAvx2>(&solve_generic_avx2, widths);
    }
#endif
    return make_table<PickDefault>(&solve_generic, widths);
  }();
  return table;
}

}  // namespace

void ldlt_solve_block(const LdltFactorView& factor, double* X, Index width) {
  if (factor.n == 0 || width == 0) return;
  const KernelTable& table = kernels();
  for (int k = 0; k < kWidthCount; ++k) {
    if (kWidths[k] == width) return table.fixed[k](factor, X);
  }
  table.any(factor, X, width);
}

}  // namespace blendcore::detail
