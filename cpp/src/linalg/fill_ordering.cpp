#include "blendcore/linalg/fill_ordering.hpp"

#include <Eigen/OrderingMethods>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "blendcore/errors.hpp"
#include "blendcore/io/validation.hpp"
#include "linalg/fill_ordering_internal.hpp"
#include "linalg/sorted_buckets.hpp"

#if BLENDCORE_HAVE_METIS
#include <metis.h>

#include <mutex>
#endif

namespace blendcore {

FillOrdering parse_fill_ordering(const std::string& ordering) {
  if (ordering == "auto") return FillOrdering::automatic;
  if (ordering == "amd") return FillOrdering::amd;
  if (ordering == "metis") return FillOrdering::metis;
  throw std::invalid_argument("ordering must be \"auto\", \"amd\" or \"metis\", got \"" +
                              ordering + "\"");
}

const char* to_string(FillOrdering ordering) {
  switch (ordering) {
    case FillOrdering::amd: return "amd";
    case FillOrdering::metis: return "metis";
    case FillOrdering::automatic: break;
  }
  return "auto";
}

bool metis_available() {
#if BLENDCORE_HAVE_METIS
  return true;
#else
  return false;
#endif
}

FillOrdering resolve_fill_ordering(FillOrdering ordering, Index n) {
  switch (ordering) {
    case FillOrdering::amd: return FillOrdering::amd;
    case FillOrdering::metis:
      if (!metis_available()) {
        throw std::invalid_argument(
            "ordering \"metis\" is not available: blendcore was built without METIS "
            "(configure with -DBLENDCORE_WITH_METIS=ON and libmetis-dev installed); use "
            "\"auto\" or \"amd\"");
      }
      return FillOrdering::metis;
    case FillOrdering::automatic: break;
  }
  return metis_available() && n >= kMetisMinRows ? FillOrdering::metis : FillOrdering::amd;
}

namespace {

/// True if every stored (row, column) has its (column, row): the rows of each column are
/// sorted, so each mirror entry is a binary search.
bool structurally_symmetric(const SparseMatrix& pattern) {
  const int* outer = pattern.outerIndexPtr();
  const int* inner = pattern.innerIndexPtr();
  if (!pattern.isCompressed()) return false;
  for (Index c = 0; c < pattern.cols(); ++c) {
    for (int p = outer[c]; p < outer[c + 1]; ++p) {
      const int r = inner[p];
      if (p > outer[c] && inner[p - 1] >= r) return false;  // unsorted or repeated rows
      if (!std::binary_search(inner + outer[r], inner + outer[r + 1], static_cast<int>(c))) {
        return false;
      }
    }
  }
  return true;
}

/// What SimplicialLDLT<…, AMDOrdering> does inside: AMD on the symmetric pattern gives the
/// inverse permutation (the elimination order); its inverse is P. Eigen's AMDOrdering first
/// forms Aᵀ + A; a pattern that is already symmetric (a mesh's always is) goes to the
/// minimum-degree routine directly — the same structure, so the same ordering, without the
/// transpose and the sum (a quarter of the ordering's time on the head).
Eigen::VectorXi amd_ordering(const SparseMatrix& pattern, bool known_symmetric) {
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> Pinv;
  if (known_symmetric || structurally_symmetric(pattern)) {
    SparseMatrix C = pattern;  // minimum_degree_ordering works in place, with elbow room
    Eigen::internal::minimum_degree_ordering(C, Pinv);
  } else {
    Eigen::AMDOrdering<int> amd;
    amd(pattern, Pinv);
  }
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P = Pinv.inverse();
  return P.indices();
}

#if BLENDCORE_HAVE_METIS

Eigen::VectorXi identity_ordering(Index n) {
  return Eigen::VectorXi::LinSpaced(n, 0, static_cast<int>(n) - 1);
}

/// The graph of a sparsity pattern in METIS's CSR form: vertex i's neighbours are
/// adjncy[xadj[i] … xadj[i+1]), sorted, without i itself. Symmetrized (an entry (r, c) makes
/// r and c neighbours of each other), so a pattern with one triangle missing still gives a
/// valid METIS graph.
struct Graph {
  std::vector<idx_t> xadj, adjncy;
};

Graph adjacency(const SparseMatrix& pattern) {
  const Index n = pattern.rows();
  std::vector<std::int64_t> start(static_cast<size_t>(n + 1), 0);
  for (Index c = 0; c < n; ++c) {
    for (SparseMatrix::InnerIterator it(pattern, c); it; ++it) {
      if (it.row() == c) continue;
      ++start[static_cast<size_t>(c + 1)];
      ++start[static_cast<size_t>(it.row() + 1)];
    }
  }
  for (Index i = 0; i < n; ++i) start[static_cast<size_t>(i + 1)] += start[static_cast<size_t>(i)];
  const std::int64_t total = start[static_cast<size_t>(n)];
  if (total > std::numeric_limits<idx_t>::max()) {
    throw std::invalid_argument("pattern has too many nonzeros for METIS's 32-bit indices");
  }
  std::vector<idx_t> neighbours(static_cast<size_t>(total));
  std::vector<std::int64_t> at(start.begin(), start.end() - 1);
  for (Index c = 0; c < n; ++c) {
    for (SparseMatrix::InnerIterator it(pattern, c); it; ++it) {
      const Index r = it.row();
      if (r == c) continue;
      neighbours[static_cast<size_t>(at[static_cast<size_t>(c)]++)] = static_cast<idx_t>(r);
      neighbours[static_cast<size_t>(at[static_cast<size_t>(r)]++)] = static_cast<idx_t>(c);
    }
  }
  // Each edge of a symmetric pattern arrives twice (from (r, c) and from (c, r)): sort each
  // list and keep one copy, compacting in place.
  Graph graph;
  detail::sort_unique_buckets(neighbours, start, n, graph.xadj);
  graph.adjncy = std::move(neighbours);
  return graph;
}

const char* metis_status_name(int status) {
  switch (status) {
    case METIS_ERROR_INPUT: return "METIS_ERROR_INPUT";
    case METIS_ERROR_MEMORY: return "METIS_ERROR_MEMORY";
    case METIS_ERROR: return "METIS_ERROR";
    default: return "unknown status";
  }
}

/// METIS 5.1 is not safe to call from several threads at once: its random numbers come from
/// the process-wide rand() (each call reseeds it with srand), and it installs process-wide
/// signal handlers for the duration of a call. Four concurrent orderings of a 22k-vertex grid
/// all differed from the serial one; serialized, every call gives the same ordering.
std::mutex& metis_mutex() {
  static std::mutex mutex;
  return mutex;
}

Eigen::VectorXi metis_ordering(const SparseMatrix& pattern) {
  const Index n = pattern.rows();
  Graph graph = adjacency(pattern);
  // METIS cannot bisect a graph without edges (or with one vertex): any order is as good.
  if (n <= 1 || graph.adjncy.empty()) return identity_ordering(n);

  idx_t options[METIS_NOPTIONS];
  METIS_SetDefaultOptions(options);
  options[METIS_OPTION_NUMBERING] = 0;
  idx_t nvtxs = static_cast<idx_t>(n);
  // METIS's convention: row k of the reordered matrix is row perm[k] of A (the elimination
  // order), and row i of A is row iperm[i] of the reordered matrix: iperm is ours.
  std::vector<idx_t> perm(static_cast<size_t>(n)), iperm(static_cast<size_t>(n));
  int status = 0;
  {
    std::lock_guard<std::mutex> lock(metis_mutex());
    status = METIS_NodeND(&nvtxs, graph.xadj.data(), graph.adjncy.data(), nullptr, options,
                          perm.data(), iperm.data());
  }
  if (status != METIS_OK) {
    throw NumericalError(std::string("blendcore: METIS_NodeND failed (") +
                         metis_status_name(status) + ") on a graph of " + std::to_string(n) +
                         " vertices");
  }
  Eigen::VectorXi ordering(n);
  std::vector<char> seen(static_cast<size_t>(n), 0);
  for (Index i = 0; i < n; ++i) {
    const idx_t p = iperm[static_cast<size_t>(i)];
    if (p < 0 || p >= nvtxs || seen[static_cast<size_t>(p)]) {
      throw NumericalError("blendcore: METIS_NodeND returned an invalid permutation");
    }
    seen[static_cast<size_t>(p)] = 1;
    ordering[i] = static_cast<int>(p);
  }
  return ordering;
}

#endif  // BLENDCORE_HAVE_METIS

}  // namespace

namespace detail {

Eigen::VectorXi fill_ordering(const SparseMatrix& pattern, FillOrdering ordering,
                              bool known_symmetric) {
  if (pattern.rows() != pattern.cols()) {
    throw std::invalid_argument("pattern must be square, got shape " +
                                shape_string(pattern.rows(), pattern.cols()));
  }
  const FillOrdering resolved = resolve_fill_ordering(ordering, pattern.rows());
  if (pattern.rows() == 0) return Eigen::VectorXi();
#if BLENDCORE_HAVE_METIS
  if (resolved == FillOrdering::metis) return metis_ordering(pattern);
#else
  (void)resolved;  // always amd here (metis threw above)
#endif
  return amd_ordering(pattern, known_symmetric);
}

}  // namespace detail

Eigen::VectorXi fill_ordering(const SparseMatrix& pattern, FillOrdering ordering) {
  return detail::fill_ordering(pattern, ordering, false);
}

}  // namespace blendcore
