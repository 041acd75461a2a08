// blendcore/blendcore.hpp — everything, for `#include <blendcore/blendcore.hpp>`.
//
// blendcore transfers facial blendshapes from a reference rig onto a new face mesh with the
// structure-aware method of Mousas & Anagnostopoulos: a per-axis distribution transfer
// (transfer/cdf_table.hpp, Eq. 2–4) followed by gradient maintenance
// (transfer/structure_aware_transfer.hpp, Eq. 5–7) on the source's gradient operator
// (transfer/gradient_operator.hpp), scored by the metric of Eq. 8 (transfer/transfer_error.hpp).
// The folders are the subsystems (ARCHITECTURE.md at the repository root has the map):
//   transfer/   the paper's method, Eq. 2–8
//   linalg/     the cached sparse factorization and its fill-reducing orderings
//   methods/    the methods the paper compares with (section 4)
//   geometry/   what those methods are built from: loops, contacts, closest points, RBF warp
//   io/         mesh files and input validation
//   correspondence/  the automatic dense correspondence between meshes of any topology
//   animation/  marker capture to blendshape weights (rigid head motion, bounded least squares,
//               Deng et al. 2006's cross-mapping) and proposed marker layouts
#pragma once

#include "blendcore/errors.hpp"
#include "blendcore/types.hpp"
#include "blendcore/version.hpp"

#include "blendcore/io/mesh_io.hpp"
#include "blendcore/io/validation.hpp"

#include "blendcore/linalg/cholesky_solver.hpp"
#include "blendcore/linalg/fill_ordering.hpp"

#include "blendcore/transfer/cdf_table.hpp"
#include "blendcore/transfer/gradient_operator.hpp"
#include "blendcore/transfer/structure_aware_transfer.hpp"
#include "blendcore/transfer/transfer_error.hpp"

#include "blendcore/geometry/boundary_loops.hpp"
#include "blendcore/geometry/closest_point.hpp"
#include "blendcore/geometry/contact_detection.hpp"
#include "blendcore/geometry/contact_shapes.hpp"
#include "blendcore/geometry/coverage_falloff.hpp"
#include "blendcore/geometry/rbf_warp.hpp"

#include "blendcore/methods/contact_aware_transfer.hpp"
#include "blendcore/methods/deformation_transfer.hpp"
#include "blendcore/methods/delta_transfer.hpp"
#include "blendcore/methods/example_based_cloning.hpp"
#include "blendcore/methods/expression_cloning.hpp"

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/correspondence/coverage.hpp"
#include "blendcore/correspondence/deformation_graph.hpp"
#include "blendcore/correspondence/fit.hpp"
#include "blendcore/correspondence/similarity_alignment.hpp"
#include "blendcore/correspondence/surface_matching.hpp"
#include "blendcore/correspondence/vertex_fit.hpp"

#include "blendcore/animation/bounded_least_squares.hpp"
#include "blendcore/animation/cross_mapping.hpp"
#include "blendcore/animation/marker_layout.hpp"
#include "blendcore/animation/marker_retargeter.hpp"
#include "blendcore/animation/rigid_head_motion.hpp"
#include "blendcore/animation/stable_markers.hpp"
#include "blendcore/animation/symmetric_smoothing.hpp"
#include "blendcore/parts/rigid_part_motion.hpp"
#include "blendcore/parts/surface_binding.hpp"
