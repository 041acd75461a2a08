#include "blendcore/transfer/structure_aware_transfer.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <memory>
#include <mutex>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "blendcore/transfer/cdf_table.hpp"
#include "blendcore/linalg/cholesky_solver.hpp"
#include "blendcore/errors.hpp"
#include "blendcore/io/validation.hpp"
#include "linalg/fill_ordering_internal.hpp"
#include "utilities/huge_pages.hpp"
#include "utilities/parallel.hpp"
#include "transfer/quantile.hpp"
#include "utilities/radix_sort.hpp"
#include "transfer/system_assembly.hpp"

namespace blendcore {

namespace {
/// Blendshapes per right-hand-side panel of the fast path (see transfer_fast).
constexpr Index kPanelShapes = 4;

/// Every coordinate of a validated stack of shape_count blendshapes must be finite; a bad one
/// is named by its index ("references[7] has a non-finite coordinate ..."), or as
/// "reference_V" when `single` (transfer()).
void validate_reference_values(const VerticesRef& references, Index shape_count, bool single) {
  if (single) {
    validate_vertices(references, "reference_V");
    return;
  }
  if (shape_count == 0) return;
  const Index n_r = references.rows() / shape_count;
  for (Index k = 0; k < shape_count; ++k) {
    const std::string item = "references[" + std::to_string(k) + "]";
    validate_vertices(references.middleRows(k * n_r, n_r), item.c_str());
  }
}
}  // namespace

struct StructureAwareTransfer::Impl {
  Vertices source;
  Index face_count = 0;
  double lam = 1.0;
  GradientWeighting weighting = GradientWeighting::uniform;
  FillOrdering ordering = FillOrdering::amd;  // resolved: amd or metis
  /// The source's triangles, kept to rebuild I + λK on demand (system_matrix()): the matrix
  /// itself is dropped after the factorization (on a 1.7M-vertex head it is 150 MB, the
  /// triangles 40 MB).
  Faces faces;
  mutable std::once_flag system_once;
  mutable SparseMatrix system;
  std::unique_ptr<CholeskySolver> factor;
  /// Kept with their rows in the factor's order (row r holds vertex factor_to_vertex[r];
  /// vertex i is row factor->permutation()[i]), so the fast path fills panels contiguously;
  /// one copy each, the reference path reads them through the permutation:
  ///   ranks_f         P of Eq. 4 for every vertex and axis, as mid-ranks (the source's half
  ///                   of the lookup table);
  ///   lam_K_source_f  λ K s, the constant part of Eq. 6's right-hand side.
  Vertices ranks_f, lam_K_source_f;
  Eigen::VectorXi factor_to_vertex;

  /// Where each source vertex reads a reference's sorted values: entry `below` and weight t
  /// of value_at_position (quantile.hpp), with the clamped ends as t = 0 at 0 or n_r − 1
  /// (the sorted arrays get one padding entry, so below + 1 is always readable);
  /// a + 0·(b − a) = a, so the values are those of the reference path. It depends only on
  /// the source's mid-ranks and the reference's vertex count n_r.
  struct LookupTable {
    Index n_r = 0;
    Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor> below;
    Vertices weight;
  };
  /// The table for the last n_r asked for is kept (a rig is usually transferred shape after
  /// shape with one vertex count); guarded by a mutex so transfers stay callable from
  /// several threads at once.
  mutable std::mutex lookup_mutex;
  mutable std::shared_ptr<const LookupTable> last_lookup;

  std::shared_ptr<const LookupTable> lookup_table(Index n_r) const {
    {
      std::lock_guard<std::mutex> lock(lookup_mutex);
      if (last_lookup && last_lookup->n_r == n_r) return last_lookup;
    }
    const Index n = ranks_f.rows();
    auto table = std::make_shared<LookupTable>();
    table->n_r = n_r;
    table->below.resize(n, 3);
    table->weight.resize(n, 3);
    for (Index r = 0; r < n; ++r) {
      for (int axis = 0; axis < 3; ++axis) {
        const double position = detail::position_of_rank(ranks_f(r, axis), n_r, n);
        Index at = 0;
        double t = 0.0;
        if (!(position > 0.0)) {
          at = 0;
        } else if (position >= static_cast<double>(n_r - 1)) {
          at = n_r - 1;
        } else {
          at = static_cast<Index>(position);
          t = position - static_cast<double>(at);
        }
        table->below(r, axis) = static_cast<std::int32_t>(at);
        table->weight(r, axis) = t;
      }
    }
    std::lock_guard<std::mutex> lock(lookup_mutex);
    last_lookup = table;
    return table;
  }

  /// Eq. 4 (or the relative form) for one blendshape, written into `out` (n by 3 block).
  template <typename Out>
  void intermediate(const CdfTable& reference, const CdfTable* neutral, Out&& out) const {
    const Index n = source.rows();
    const int* row_of = factor->permutation().data();
    for (Index i = 0; i < n; ++i) {
      for (int axis = 0; axis < 3; ++axis) {
        const double r = ranks_f(row_of[i], axis);
        double f = reference.quantile_of_rank(axis, r, n);
        if (neutral != nullptr) f += source(i, axis) - neutral->quantile_of_rank(axis, r, n);
        out(i, axis) = f + lam_K_source_f(row_of[i], axis);
      }
    }
  }

  /// All blendshapes of a validated stack in one multi-column solve; neutral may be null.
  /// The reference path: a CdfTable per blendshape and Eigen's per-column solve.
  Vertices transfer_stacked(const VerticesRef& references, Index shape_count,
                            const CdfTable* neutral) const {
    const Index n = source.rows();
    if (shape_count == 0) return Vertices(0, 3);
    const Index n_r = references.rows() / shape_count;
    Eigen::MatrixXd rhs(n, 3 * shape_count);
    for (Index k = 0; k < shape_count; ++k) {
      const CdfTable reference(references.middleRows(k * n_r, n_r));
      intermediate(reference, neutral, rhs.middleCols(3 * k, 3));
    }
    const Eigen::MatrixXd x = factor->solve_reference(rhs);
    Vertices out(n * shape_count, 3);
    for (Index k = 0; k < shape_count; ++k) out.middleRows(k * n, n) = x.middleCols(3 * k, 3);
    return out;
  }

  /// The fast path; same result as transfer_stacked. neutral_V may be null (absolute mode).
  /// The references' values are checked for inf and NaN by the sorts (radix_sort_values), not
  /// in a sweep of their own (a batch onto the head is 34 MB, and the sorts read it anyway):
  /// if one is found, validate_reference_values names it once the threads are done.
  Vertices transfer_fast(const VerticesRef& references, Index shape_count,
                         const VerticesRef* neutral_V, const TransferOptions& options,
                         bool single) const {
    const Index n = source.rows();
    if (shape_count == 0) return Vertices(0, 3);
    const Index n_r = references.rows() / shape_count;
    const int* to_vertex = factor_to_vertex.data();

    const std::shared_ptr<const LookupTable> table = lookup_table(n_r);
    const auto& below = table->below;
    const auto& weight = table->weight;
    auto lookup = [&](const double* sorted, Index r, int axis) {
      const double* p = sorted + below(r, axis);
      const double a = p[0];
      return a + weight(r, axis) * (p[1] - a);
    };

    // Relative mode: s − T_n(s) per vertex, once per call, in factor order; the per-shape
    // sum below is then (T_r(s) + (s − T_n(s))) + λKs, the reference path's order.
    Vertices neutral_term;
    if (neutral_V != nullptr) {
      neutral_term.resize(n, 3);
      std::vector<double> sorted(static_cast<size_t>(n_r + 1));
      detail::RadixScratch scratch;
      for (int axis = 0; axis < 3; ++axis) {
        // The neutral was validated up front (validate_neutral).
        (void)detail::radix_sort_values(neutral_V->data() + axis, n_r, neutral_V->rowStride(),
                                        sorted.data(), scratch);
        sorted[static_cast<size_t>(n_r)] = sorted[static_cast<size_t>(n_r - 1)];
        for (Index r = 0; r < n; ++r) {
          neutral_term(r, axis) =
              source(factor_to_vertex[r], axis) - lookup(sorted.data(), r, axis);
        }
      }
    }

    // Panels of up to kPanelShapes blendshapes (3 columns each), widest first: 12 columns
    // measured fastest on the head (2.6 MB a panel; 9 columns, which fit a 2 MiB L2, were
    // no faster).
    struct Panel { Index first_shape, shapes; };
    std::vector<Panel> panels;
    for (Index k = 0; k < shape_count;) {
      Index s = kPanelShapes;
      while (s > shape_count - k) s /= 2;
      panels.push_back({k, s});
      k += s;
    }
    const int available = detail::resolve_thread_count(options.threads);
    const int workers = static_cast<int>(std::min<Index>(available, static_cast<Index>(panels.size())));
    // Per-thread buffers, grown as needed and never zero-filled (every entry is written
    // before it is read).
    struct Buffer {
      std::unique_ptr<double[]> data;
      Index size = 0;
      double* reserve(Index count) {
        if (count > size) {
          data.reset(new double[static_cast<size_t>(count)]);
          size = count;
          detail::advise_huge_pages(data.get(), static_cast<size_t>(count) * sizeof(double));
        }
        return data.get();
      }
    };
    struct Buffers {
      Buffer panel, sorted;
      detail::RadixScratch scratch;
    };
    Vertices out(n * shape_count, 3);
    detail::advise_huge_pages(out.data(), static_cast<size_t>(out.size()) * sizeof(double));
    const Index stride = references.rowStride();
    std::atomic<bool> finite{true};        // the solution
    std::atomic<bool> finite_input{true};  // the references, as their sorts find them
    const Index padded = n_r + 1;
    auto reference_axis = [&](Index shape, int axis) {
      return references.data() + shape * n_r * stride + axis;
    };
    // Panel rows [begin, end) of the panel's shape s (panel width W) from that shape's sorted
    // axes (each with the padding entry n_r). Shape by shape, so the three sorted arrays in
    // use (n_r values each) stay in cache while the panel is filled (interleaving a panel's
    // shapes into one look-up measured 15 % slower on the head: 12 arrays evict the panel).
    auto fill_rows = [&](double* panel, Index W, Index s, const double* sorted, Index begin,
                         Index end) {
      double* row = panel + begin * W + 3 * s;
      for (Index r = begin; r < end; ++r, row += W) {
        for (int axis = 0; axis < 3; ++axis) {
          const double* p = sorted + axis * padded + below(r, axis);
          const double a = p[0];
          double f = a + weight(r, axis) * (p[1] - a);
          if (neutral_V != nullptr) f += neutral_term(r, axis);
          row[axis] = f + lam_K_source_f(r, axis);
        }
      }
    };
    // Sorts axis `axis` of global shape `shape` into sorted + axis·padded and pads it.
    auto sort_into = [&](double* sorted, Index shape, int axis, detail::RadixScratch& scratch) {
      double* column = sorted + axis * padded;
      if (!detail::radix_sort_values(reference_axis(shape, axis), n_r, stride, column, scratch)) {
        finite_input = false;
      }
      column[n_r] = column[n_r - 1];
    };
    // Solution rows [begin, end) of a panel of S shapes (the first is global shape `first`)
    // back in vertex order, in one pass over the panel; false if a value is inf or NaN.
    auto scatter_rows = [&](const double* panel, Index S, Index first, Index begin, Index end) {
      const Index W = 3 * S;
      double* o = out.data() + first * n * 3;
      double check = 0.0;  // stays 0 unless a value is inf or NaN
      for (Index r = begin; r < end; ++r) {
        const double* x = panel + r * W;
        double* row = o + static_cast<Index>(to_vertex[r]) * 3;
        for (Index s = 0; s < S; ++s, x += 3, row += n * 3) {
          row[0] = x[0];
          row[1] = x[1];
          row[2] = x[2];
          check += (x[0] - x[0]) + (x[1] - x[1]) + (x[2] - x[2]);
        }
      }
      return check == 0.0;
    };

    // Two ways to use several threads. Panels of a small mesh fit in a core's cache: each
    // thread takes whole panels. A single panel (one blendshape, the interactive case), or
    // panels too big to keep one per thread (a large mesh, where the solve streams L from
    // memory anyway), are worked one at a time by one team of threads that sorts the axes,
    // fills rows, solves split along the elimination tree and scatters rows together.
    const Index widest_panel_bytes = n * 3 * panels.front().shapes * Index(sizeof(double));
    // A lone panel is worked by a team only where splitting its solve pays (16k+ vertices,
    // CholeskySolver::kSplitMinRows; the face region gains nothing, the head 15 %, 105k
    // vertices 40 %). Building the split happens here, before any team starts.
    const bool split_pays = available > 1 && factor->prepare_split_solve(available);
    const bool lone_panel = panels.size() == 1 && split_pays;
    if (available > 1 && (lone_panel || widest_panel_bytes > options.panel_per_thread_bytes)) {
      const Index S_max = panels.front().shapes;
      Buffer panel_buffer, sorted_buffer;
      double* const panel = panel_buffer.reserve(n * 3 * S_max);
      double* const sorted = sorted_buffer.reserve(3 * padded);
      std::array<detail::RadixScratch, 3> scratch;  // per axis: each axis is one task
      constexpr Index kRowChunk = 2048;
      const Index chunks = (n + kRowChunk - 1) / kRowChunk;
      detail::run_team(available, [&](detail::Team& team) {
        for (const Panel& p : panels) {  // every thread walks the same panels (SPMD)
          const Index S = p.shapes;
          for (Index s = 0; s < S; ++s) {  // shape by shape: one set of sorted axes in memory
            team.for_each(3, [&](Index axis, int) {
              sort_into(sorted, p.first_shape + s, static_cast<int>(axis),
                        scratch[static_cast<size_t>(axis)]);
            });
            team.for_each(chunks, [&](Index c, int) {
              fill_rows(panel, 3 * S, s, sorted, c * kRowChunk, std::min(n, (c + 1) * kRowChunk));
            });
          }
          factor->solve_permuted(panel, 3 * S, team);
          team.for_each(chunks, [&](Index c, int) {
            if (!scatter_rows(panel, S, p.first_shape, c * kRowChunk,
                              std::min(n, (c + 1) * kRowChunk))) {
              finite = false;
            }
          });
        }
      });
    } else {
      std::vector<Buffers> buffers(static_cast<size_t>(std::max(workers, 1)));
      detail::parallel_tasks(static_cast<Index>(panels.size()), workers, [&](Index t, int worker) {
        const Panel p = panels[static_cast<size_t>(t)];
        const Index W = 3 * p.shapes;
        Buffers& b = buffers[static_cast<size_t>(worker)];
        double* panel = b.panel.reserve(n * W);
        double* sorted = b.sorted.reserve(3 * padded);
        for (Index s = 0; s < p.shapes; ++s) {
          for (int axis = 0; axis < 3; ++axis) sort_into(sorted, p.first_shape + s, axis, b.scratch);
          fill_rows(panel, W, s, sorted, 0, n);
        }
        factor->solve_permuted(panel, W);
        if (!scatter_rows(panel, p.shapes, p.first_shape, 0, n)) finite = false;
      });
    }
    if (!finite_input) {
      validate_reference_values(references, shape_count, single);  // throws, naming the value
      // Not reached: the sorts and validate_vertices test the same exponent bits.
      throw std::invalid_argument("references have a non-finite coordinate");
    }
    if (!finite) {
      throw NumericalError("blendcore: the sparse solve produced non-finite values");
    }
    return out;
  }

  /// Solves (I + λK) X = B for an n by c right-hand side (columns independent).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& rhs) const { return factor->solve(rhs); }

  /// `references` has passed validate_reference_layout; `single`: it came from transfer().
  Vertices run(const VerticesRef& references, Index shape_count, const VerticesRef* neutral_V,
               const TransferOptions& options, bool single) const {
    if (options.method == TransferMethod::reference) {
      validate_reference_values(references, shape_count, single);
      if (neutral_V == nullptr) return transfer_stacked(references, shape_count, nullptr);
      const CdfTable neutral(*neutral_V);
      return transfer_stacked(references, shape_count, &neutral);
    }
    return transfer_fast(references, shape_count, neutral_V, options, single);
  }
};

namespace {

// The layout of a stack of shape_count blendshapes (3 columns, equal vertex counts); the
// values are checked by validate_reference_values (the fast path: by its sorts).
void validate_reference_layout(const VerticesRef& references, Index shape_count,
                               const char* name) {
  if (references.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have 3 columns (x, y, z), got shape " +
                                shape_string(references.rows(), references.cols()));
  }
  if (shape_count == 0 && references.rows() == 0) return;  // an empty batch
  if (shape_count < 1 || references.rows() < shape_count ||
      references.rows() % shape_count != 0) {
    std::ostringstream out;
    out << name << " must stack shape_count = " << shape_count
        << " blendshapes of equal vertex count (>= 1), got " << references.rows() << " rows";
    throw std::invalid_argument(out.str());
  }
}

void validate_neutral(const VerticesRef& reference_neutral, Index reference_rows) {
  validate_vertices(reference_neutral, "reference_neutral");
  if (reference_neutral.rows() != reference_rows) {
    std::ostringstream out;
    out << "reference_neutral must have the reference's vertex count " << reference_rows
        << ", got " << reference_neutral.rows();
    throw std::invalid_argument(out.str());
  }
}

}  // namespace


TransferMethod parse_transfer_method(const std::string& method) {
  if (method == "fast") return TransferMethod::fast;
  if (method == "reference") return TransferMethod::reference;
  throw std::invalid_argument("method must be \"fast\" or \"reference\", got \"" + method +
                              "\"");
}

const char* to_string(TransferMethod method) {
  return method == TransferMethod::reference ? "reference" : "fast";
}

StructureAwareTransfer::StructureAwareTransfer(const VerticesRef& V, const FacesRef& F,
                                               double lam, GradientWeighting weighting,
                                               FillOrdering requested) {
  validate_mesh(V, F, "V", "F");
  validate_lambda(lam, "lam");
  auto impl = std::make_unique<Impl>();
  impl->source = V;
  impl->face_count = F.rows();
  impl->lam = lam;
  impl->weighting = weighting;
  const Index n = V.rows();
  impl->ordering = resolve_fill_ordering(requested, n);

  // The fill-reducing ordering needs only the mesh's connectivity: compute it on a second
  // thread while this one builds K, I + λK, λKs and the source's CDF ranks (joined before
  // anything throws out of this scope). On the head the ordering (AMD, 8 ms) is the longer
  // of the two.
  SparseMatrix pattern = detail::mesh_pattern(F, n);
  Eigen::VectorXi ordering;
  std::exception_ptr ordering_error;
  std::thread ordering_thread([&, resolved = impl->ordering] {
    try {
      ordering = detail::fill_ordering(pattern, resolved, /*known_symmetric=*/true);
    } catch (...) {
      ordering_error = std::current_exception();
    }
  });
  struct Join {
    std::thread& t;
    ~Join() { if (t.joinable()) t.join(); }
  } join{ordering_thread};

  Vertices lam_K_source;
  SparseMatrix system = detail::system_matrix_of(V, F, lam, weighting, pattern, &lam_K_source);
  impl->faces = F;
  Vertices source_ranks = CdfTable(V).mid_ranks();  // P of Eq. 4 per vertex and axis

  ordering_thread.join();
  if (ordering_error) std::rethrow_exception(ordering_error);
  pattern = SparseMatrix();  // not needed any more: free it before the factor is allocated
  // The per-vertex tables in the factor's order (row ordering[i] holds vertex i; the
  // ordering is a permutation, fill_ordering checks it), the vertex-order ones released
  // before the factor is allocated.
  impl->factor_to_vertex.resize(n);
  impl->ranks_f.resize(n, 3);
  impl->lam_K_source_f.resize(n, 3);
  for (Index i = 0; i < n; ++i) {
    const Index r = ordering[i];
    impl->factor_to_vertex[r] = static_cast<int>(i);
    impl->ranks_f.row(r) = source_ranks.row(i);
    impl->lam_K_source_f.row(r) = lam_K_source.row(i);
  }
  source_ranks = Vertices();
  lam_K_source = Vertices();
  impl->factor = std::make_unique<CholeskySolver>(std::move(system), ordering);
  impl_ = std::move(impl);
}

StructureAwareTransfer::~StructureAwareTransfer() = default;
StructureAwareTransfer::StructureAwareTransfer(StructureAwareTransfer&&) noexcept = default;
StructureAwareTransfer& StructureAwareTransfer::operator=(StructureAwareTransfer&&) noexcept =
    default;

Vertices StructureAwareTransfer::transfer(const VerticesRef& reference_V) const {
  return transfer(reference_V, TransferOptions{});
}

Vertices StructureAwareTransfer::transfer(const VerticesRef& reference_V,
                                          const VerticesRef& reference_neutral) const {
  return transfer(reference_V, reference_neutral, TransferOptions{});
}

Vertices StructureAwareTransfer::transfer_many(const VerticesRef& references,
                                               Index shape_count) const {
  return transfer_many(references, shape_count, TransferOptions{});
}

Vertices StructureAwareTransfer::transfer_many(const VerticesRef& references, Index shape_count,
                                               const VerticesRef& reference_neutral) const {
  return transfer_many(references, shape_count, reference_neutral, TransferOptions{});
}

Vertices StructureAwareTransfer::transfer(const VerticesRef& reference_V,
                                          const TransferOptions& options) const {
  validate_vertex_shape(reference_V, "reference_V");
  return impl_->run(reference_V, 1, nullptr, options, /*single=*/true);
}

Vertices StructureAwareTransfer::transfer(const VerticesRef& reference_V,
                                          const VerticesRef& reference_neutral,
                                          const TransferOptions& options) const {
  validate_vertex_shape(reference_V, "reference_V");
  validate_neutral(reference_neutral, reference_V.rows());
  return impl_->run(reference_V, 1, &reference_neutral, options, /*single=*/true);
}

Vertices StructureAwareTransfer::transfer_many(const VerticesRef& references, Index shape_count,
                                               const TransferOptions& options) const {
  validate_reference_layout(references, shape_count, "references");
  return impl_->run(references, shape_count, nullptr, options, /*single=*/false);
}

Vertices StructureAwareTransfer::transfer_many(const VerticesRef& references, Index shape_count,
                                               const VerticesRef& reference_neutral,
                                               const TransferOptions& options) const {
  validate_reference_layout(references, shape_count, "references");
  validate_neutral(reference_neutral, shape_count > 0 ? references.rows() / shape_count
                                                     : reference_neutral.rows());
  return impl_->run(references, shape_count, &reference_neutral, options, /*single=*/false);
}

std::vector<Vertices> StructureAwareTransfer::transfer_many(
    const std::vector<Eigen::MatrixXd>& references) const {
  if (references.empty()) return {};
  validate_shape_list(references, -1, "references");
  const Index n_r = references.front().rows();
  RowMatrixXd stacked(n_r * static_cast<Index>(references.size()), 3);
  for (size_t k = 0; k < references.size(); ++k) {
    stacked.middleRows(static_cast<Index>(k) * n_r, n_r) = references[k];
  }
  const Vertices out = transfer_many(stacked, static_cast<Index>(references.size()));
  const Index n = impl_->source.rows();
  std::vector<Vertices> result(references.size());
  for (size_t k = 0; k < references.size(); ++k) {
    result[k] = out.middleRows(static_cast<Index>(k) * n, n);
  }
  return result;
}

Vertices StructureAwareTransfer::maintain_gradients(const VerticesRef& f) const {
  validate_vertices(f, "f");
  if (f.rows() != impl_->source.rows()) {
    throw std::invalid_argument("f must have the source's shape " +
                                shape_string(impl_->source.rows(), 3) + ", got " +
                                shape_string(f.rows(), f.cols()));
  }
  const int* row_of = impl_->factor->permutation().data();
  Eigen::MatrixXd rhs(f.rows(), 3);
  for (Index i = 0; i < f.rows(); ++i) rhs.row(i) = f.row(i) + impl_->lam_K_source_f.row(row_of[i]);
  return impl_->solve(rhs);
}

Index StructureAwareTransfer::vertex_count() const { return impl_->source.rows(); }
Index StructureAwareTransfer::face_count() const { return impl_->face_count; }
double StructureAwareTransfer::lam() const { return impl_->lam; }
GradientWeighting StructureAwareTransfer::weighting() const { return impl_->weighting; }
const Vertices& StructureAwareTransfer::source_vertices() const { return impl_->source; }
const SparseMatrix& StructureAwareTransfer::system_matrix() const {
  const Impl& impl = *impl_;
  std::call_once(impl.system_once, [&] {
    impl.system = detail::system_matrix_of(impl.source, impl.faces, impl.lam, impl.weighting,
                                           detail::mesh_pattern(impl.faces, impl.source.rows()),
                                           nullptr);
  });
  return impl.system;
}
Index StructureAwareTransfer::factor_nonzeros() const {
  return impl_->factor->factor_nonzeros();
}

FillOrdering StructureAwareTransfer::fill_ordering() const { return impl_->ordering; }

}  // namespace blendcore
