// blendcore/blendcore.hpp — everything, for `#include <blendcore/blendcore.hpp>`.
//
// blendcore transfers facial blendshapes from a reference rig onto a new face mesh with the
// structure-aware method of Mousas & Anagnostopoulos: a per-axis distribution transfer
// (cdf_table.hpp, Eq. 2–4) followed by gradient maintenance (structure_aware_transfer.hpp,
// Eq. 5–7) on the source's gradient operator (gradient_operator.hpp), scored by the metric
// of Eq. 8 (transfer_error.hpp).
#pragma once

#include "blendcore/boundary_loops.hpp"
#include "blendcore/cdf_table.hpp"
#include "blendcore/cholesky_solver.hpp"
#include "blendcore/closest_point.hpp"
#include "blendcore/contact_aware_transfer.hpp"
#include "blendcore/contact_detection.hpp"
#include "blendcore/deformation_transfer.hpp"
#include "blendcore/delta_transfer.hpp"
#include "blendcore/errors.hpp"
#include "blendcore/example_based_cloning.hpp"
#include "blendcore/expression_cloning.hpp"
#include "blendcore/fill_ordering.hpp"
#include "blendcore/gradient_operator.hpp"
#include "blendcore/mesh_io.hpp"
#include "blendcore/rbf_warp.hpp"
#include "blendcore/structure_aware_transfer.hpp"
#include "blendcore/transfer_error.hpp"
#include "blendcore/types.hpp"
#include "blendcore/validation.hpp"
#include "blendcore/version.hpp"
