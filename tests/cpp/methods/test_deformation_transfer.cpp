// Tests for blendcore/methods/deformation_transfer.hpp (Sumner & Popović 2004), delta_transfer.hpp and
// boundary_loops.hpp: an independent dense least-squares solve, self-transfer, the neutral,
// several connected components, a triangle correspondence and bad input.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <blendcore/geometry/boundary_loops.hpp>
#include <blendcore/methods/contact_aware_transfer.hpp>
#include <blendcore/geometry/contact_detection.hpp>
#include <blendcore/methods/deformation_transfer.hpp>
#include <blendcore/methods/delta_transfer.hpp>
#include <cmath>
#include <numeric>
#include <random>
#include <set>
#include <stdexcept>

#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_meshes::grid;
using test_meshes::Mesh;

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}

/// A bend and a bulge of V: a smooth non-rigid deformation.
Vertices deform(const Vertices& V) {
  Vertices r = V;
  for (Index i = 0; i < V.rows(); ++i) {
    const double x = V(i, 0), y = V(i, 1);
    const double angle = 0.5 * y;
    r(i, 0) = std::cos(angle) * x - std::sin(angle) * V(i, 2);
    r(i, 2) = std::sin(angle) * x + std::cos(angle) * V(i, 2) +
              0.2 * std::exp(-6.0 * ((x - 0.5) * (x - 0.5) + (y - 0.5) * (y - 0.5)));
  }
  return r;
}

/// Sumner & Popović's frame, written out independently of the library.
Eigen::Matrix3d frame(const Vertices& V, const Eigen::RowVector3i& f) {
  const Eigen::Vector3d a = V.row(f(0)).transpose(), b = V.row(f(1)).transpose(),
                        c = V.row(f(2)).transpose();
  const Eigen::Vector3d n = (b - a).cross(c - a);
  Eigen::Matrix3d M;
  M << b - a, c - a, n / std::sqrt(n.norm());
  return M;
}

/// Dense minimum-norm least squares over [vertices; fourth vertices] with Eigen's complete
/// orthogonal decomposition, then the documented translation fix.
Vertices dense_deformation_transfer(const Vertices& S, const Faces& F, const Vertices& n,
                                    const Vertices& r) {
  const Index nv = S.rows(), m = F.rows();
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * m, nv + m);
  Eigen::MatrixXd c(3 * m, 3);
  for (Index j = 0; j < m; ++j) {
    const Eigen::RowVector3i f = F.row(j);
    const Eigen::Matrix3d W = frame(S, f).inverse();
    const Eigen::Matrix3d Q = frame(r, f) * frame(n, f).inverse();
    for (int col = 0; col < 3; ++col) {
      const Index row = 3 * j + col;
      A(row, f(0)) -= W(0, col) + W(1, col) + W(2, col);
      A(row, f(1)) += W(0, col);
      A(row, f(2)) += W(1, col);
      A(row, nv + j) += W(2, col);
      c.row(row) = Q.col(col).transpose();
    }
  }
  const Eigen::MatrixXd X = A.completeOrthogonalDecomposition().solve(c).topRows(nv);
  Eigen::RowVector3d want = Eigen::RowVector3d::Zero(), have = Eigen::RowVector3d::Zero();
  for (Index j = 0; j < m; ++j) {
    for (int k = 0; k < 3; ++k) {
      want += r.row(F(j, k)) - n.row(F(j, k));
      have += X.row(F(j, k)) - S.row(F(j, k));
    }
  }
  Vertices out = X;
  out.rowwise() += (want - have) / static_cast<double>(3 * m);
  return out;
}

TEST(DeformationTransfer, MatchesADenseLeastSquaresSolve) {
  const Mesh reference = grid(4, 5, 1.0, 1.0, 0.3);
  Vertices S = reference.V;
  for (Index i = 0; i < S.rows(); ++i) {
    S(i, 0) *= 1.4;
    S(i, 2) += 0.15 * std::sin(5.0 * S(i, 1));
  }
  const Vertices r = deform(reference.V);
  const DeformationTransfer solver(S, reference.F, reference.V, reference.F);
  const Vertices o = solver.transfer(r);
  const Vertices expected = dense_deformation_transfer(S, reference.F, reference.V, r);
  EXPECT_LT(relative_error(o, expected), 1e-9);
  EXPECT_GT(relative_error(o, S + (r - reference.V)), 1e-3);  // not the delta transfer
  EXPECT_EQ(solver.component_count(), 1);
  EXPECT_EQ(solver.system_size(), S.rows() + reference.F.rows() - 1);
}

TEST(DeformationTransfer, SelfTransferReproducesTheReference) {
  const Mesh mesh = grid(8, 9, 1.0, 1.0, 0.2);
  const Vertices r = deform(mesh.V);
  const DeformationTransfer solver(mesh.V, mesh.F, mesh.V, mesh.F);
  EXPECT_LT(relative_error(solver.transfer(r), r), 1e-10);
  EXPECT_LT(relative_error(solver.transfer(r) - mesh.V, r - mesh.V), 1e-9);
}

TEST(DeformationTransfer, NeutralReturnsTheSource) {
  const Mesh mesh = grid(6, 6, 1.0, 1.0, 0.2);
  const Vertices S = deform(mesh.V) * 2.0;
  const DeformationTransfer solver(S, mesh.F, mesh.V, mesh.F);
  EXPECT_LT((solver.transfer(mesh.V) - S).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(DeformationTransfer, EachComponentKeepsItsOwnTranslation) {
  // Two grids side by side, the second moved by its own displacement in the blendshape.
  const Mesh a = grid(4, 4, 1.0, 1.0, 0.2);
  const Index na = a.V.rows();
  Vertices V(2 * na, 3);
  V.topRows(na) = a.V;
  V.bottomRows(na) = a.V;
  V.bottomRows(na).col(0).array() += 3.0;
  Faces F(2 * a.F.rows(), 3);
  F.topRows(a.F.rows()) = a.F;
  F.bottomRows(a.F.rows()) = a.F.array() + static_cast<int>(na);
  Vertices r = V;
  r.topRows(na) = deform(a.V);
  r.bottomRows(na).rowwise() += Eigen::RowVector3d(0.1, -0.4, 0.7);
  const DeformationTransfer solver(V, F, V, F);
  EXPECT_EQ(solver.component_count(), 2);
  EXPECT_LT(relative_error(solver.transfer(r), r), 1e-10);
}

TEST(DeformationTransfer, TriangleCorrespondenceForAnotherTriangulation) {
  const Mesh mesh = grid(5, 4, 1.0, 1.0, 0.25);
  std::vector<int> order(static_cast<size_t>(mesh.F.rows()));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(7));
  Faces Fs(mesh.F.rows(), 3);
  for (Index j = 0; j < Fs.rows(); ++j) {
    const Eigen::RowVector3i f = mesh.F.row(order[static_cast<size_t>(j)]);
    Fs.row(j) << f(1), f(2), f(0);  // same triangle, other first corner
  }
  const Vertices S = mesh.V * 1.5;
  const Vertices r = deform(mesh.V);
  const Vertices same = DeformationTransfer(S, mesh.F, mesh.V, mesh.F).transfer(r);
  const Vertices mapped = DeformationTransfer(S, Fs, mesh.V, mesh.F, order).transfer(r);
  EXPECT_LT(relative_error(mapped, same), 1e-9);
}

TEST(DeformationTransfer, TransferManyEqualsTransfer) {
  const Mesh mesh = grid(5, 5, 1.0, 1.0, 0.2);
  const Vertices S = mesh.V * 0.7;
  const DeformationTransfer solver(S, mesh.F, mesh.V, mesh.F);
  const Vertices r1 = deform(mesh.V), r2 = deform(r1);
  RowMatrixXd stacked(2 * mesh.V.rows(), 3);
  stacked << r1, r2;
  const Vertices many = solver.transfer_many(stacked, 2);
  EXPECT_LT(relative_error(many.topRows(S.rows()), solver.transfer(r1)), 1e-12);
  EXPECT_LT(relative_error(many.bottomRows(S.rows()), solver.transfer(r2)), 1e-12);
  EXPECT_EQ(solver.transfer_many(RowMatrixXd(0, 3), 0).rows(), 0);
}

TEST(DeformationTransfer, BadInputThrowsInvalidArgument) {
  const Mesh mesh = grid(3, 3);
  EXPECT_THROW(DeformationTransfer(mesh.V, mesh.F, mesh.V, mesh.F.topRows(4)),
               std::invalid_argument);
  EXPECT_THROW(DeformationTransfer(mesh.V, mesh.F, mesh.V, mesh.F, std::vector<int>{0, 1}),
               std::invalid_argument);
  std::vector<int> out_of_range(static_cast<size_t>(mesh.F.rows()), static_cast<int>(mesh.F.rows()));
  EXPECT_THROW(DeformationTransfer(mesh.V, mesh.F, mesh.V, mesh.F, out_of_range),
               std::invalid_argument);
  const DeformationTransfer solver(mesh.V, mesh.F, mesh.V, mesh.F);
  EXPECT_THROW(solver.transfer(mesh.V.topRows(3)), std::invalid_argument);
  Vertices bad = mesh.V;
  bad(0, 0) = std::nan("");
  EXPECT_THROW(solver.transfer(bad), std::invalid_argument);
  try {
    solver.transfer(bad);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reference_V"), std::string::npos);
  }
}

TEST(DeltaTransfer, CopiesDisplacements) {
  const Mesh mesh = grid(3, 4);
  const Vertices S = mesh.V * 2.0;
  const Vertices r = deform(mesh.V);
  const DeltaTransfer solver(S, mesh.F, mesh.V);
  EXPECT_LT((solver.transfer(r) - (S + r - mesh.V)).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_THROW(DeltaTransfer(S, mesh.F, mesh.V.topRows(5)), std::invalid_argument);
  EXPECT_THROW(solver.transfer(r.topRows(5)), std::invalid_argument);
}

TEST(BoundaryLoops, GridHasOneLoopAndAHoleIsAnOpening) {
  const Mesh mesh = grid(4, 6);
  const auto loops = boundary_loops(mesh.F, mesh.V.rows());
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0].size(), 2u * (4 + 6));
  EXPECT_TRUE(find_openings(mesh.V, mesh.F).empty());
  // Remove the two triangles of one inner square: a 4-vertex opening appears.
  Faces holed(mesh.F.rows() - 2, 3);
  Index row = 0;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    if (f / 2 == 2 * 6 + 3) continue;
    holed.row(row++) = mesh.F.row(f);
  }
  const auto openings = find_openings(mesh.V, holed);
  ASSERT_EQ(openings.size(), 1u);
  EXPECT_EQ(openings[0].size(), 4u);
  const Faces spanned = span_opening(mesh.V, openings[0]);
  EXPECT_EQ(spanned.rows(), 2);
  std::set<int> used(spanned.data(), spanned.data() + spanned.size());
  EXPECT_EQ(used, std::set<int>(openings[0].begin(), openings[0].end()));
}

TEST(BoundaryLoops, ADanglingTriangleIsNoOpening) {
  // a grid with a hole, and a triangle dangling off an interior edge (a non-manifold edge, as
  // scans have): the hole is still the one opening, and no opening has fewer than 3 vertices
  const Mesh mesh = grid(4, 6);
  Vertices V(mesh.V.rows() + 1, 3);
  V.topRows(mesh.V.rows()) = mesh.V;
  V.row(mesh.V.rows()) = Eigen::RowVector3d(0.5, 0.5, 0.3);
  Faces F(mesh.F.rows() - 1, 3);
  Index row = 0;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    if (f / 2 == 2 * 6 + 3) continue;
    F.row(row++) = mesh.F.row(f);
  }
  F.row(row) << mesh.F(0, 0), mesh.F(0, 1), static_cast<int>(mesh.V.rows());
  const auto loops = boundary_loops(F, V.rows());
  const auto openings = find_openings(V, F);
  ASSERT_EQ(openings.size(), 1u) << loops.size() << " loops";
  EXPECT_EQ(openings[0].size(), 4u);
  for (const auto& opening : openings) EXPECT_GE(opening.size(), 3u);
}

TEST(ContactAwareTransfer, SelfTransferAndNeutralOnAHoledGrid) {
  const Mesh mesh = grid(6, 6, 1.0, 1.0, 0.2);
  Faces holed(mesh.F.rows() - 2, 3);
  Index row = 0;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    if (f / 2 == 3 * 6 + 3) continue;
    holed.row(row++) = mesh.F.row(f);
  }
  const Vertices r = deform(mesh.V);
  const ContactAwareTransfer self(mesh.V, holed, mesh.V, holed, r, 1);
  EXPECT_EQ(self.openings().size(), 1u);
  EXPECT_EQ(self.virtual_faces().rows(), 2);
  EXPECT_LT(relative_error(self.transfer(r), r), 1e-10);
  const Vertices S = mesh.V * 1.3;
  const ContactAwareTransfer other(S, holed, mesh.V, holed, r, 1);
  EXPECT_LT((other.transfer(mesh.V) - S).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_THROW(ContactAwareTransfer(S, holed, mesh.V, mesh.F, r, 1), std::invalid_argument);
  // Without contact shapes and with no Laplacian or virtual triangles it is plain DT.
  ContactAwareOptions plain;
  plain.openings = std::vector<std::vector<int>>{};
  plain.laplacian_weight = 0.0;
  const ContactAwareTransfer bare(S, holed, mesh.V, holed, plain);
  EXPECT_EQ(bare.virtual_faces().rows(), 0);
  EXPECT_EQ(bare.contacts().size(), 0u);
  EXPECT_LT(relative_error(bare.transfer(r), DeformationTransfer(S, holed, mesh.V, holed).transfer(r)),
            1e-9);
}

TEST(ContactAwareTransfer, ClosesASlitThatDeformationTransferLeavesOpen) {
  // A 12 x 12 grid with a slit (the squares of row 5, columns 2..8 removed): an "eye" whose
  // upper lid is row 6 and lower lid row 5. The reference closes it: the upper lid comes down
  // onto the lower one, the rows above follow with a decaying pull.
  const int rows = 12, cols = 12;
  const Mesh mesh = grid(rows, cols, 1.0, 1.0, 0.0);
  auto id = [cols](int i, int j) { return i * (cols + 1) + j; };
  Faces F(mesh.F.rows() - 2 * 7, 3);
  Index row = 0;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    const Index square = f / 2, i = square / cols, j = square % cols;
    if (i == 5 && j >= 2 && j <= 8) continue;
    F.row(row++) = mesh.F.row(f);
  }
  const double h = 1.0 / rows;
  Vertices closed = mesh.V;
  for (int i = 6; i <= rows; ++i) {
    for (int j = 3; j <= 8; ++j) closed(id(i, j), 1) -= h * std::exp(-0.7 * (i - 6));
  }
  // The source: the same face with a taller slit (rows above it pushed up by h / 2).
  Vertices S = mesh.V;
  for (int i = 6; i <= rows; ++i) {
    for (int j = 0; j <= cols; ++j) S(id(i, j), 1) += 0.5 * h;
  }
  const ContactAwareTransfer ca(S, F, mesh.V, F, closed, 1);
  ASSERT_EQ(ca.openings().size(), 1u);
  ASSERT_GE(ca.contacts().size(), 5u);
  const Vertices o_ca = ca.transfer(closed);
  const Vertices o_dt = DeformationTransfer(S, F, mesh.V, F).transfer(closed);
  const Contacts found = find_contacts(mesh.V, F, closed);
  const Eigen::VectorXd gap_dt = contact_gaps(o_dt, F, found);
  const Eigen::VectorXd gap_ca = contact_gaps(o_ca, F, found);
  // measured: DT leaves h/2 everywhere (0.042), CA 0.0008 mean / 0.0019 max
  EXPECT_GT(gap_dt.mean(), 0.2 * h);   // DT keeps part of the source's taller slit
  EXPECT_LT(gap_ca.mean(), 0.25 * gap_dt.mean());
  EXPECT_LT(gap_ca.maxCoeff(), 0.5 * gap_dt.maxCoeff());
}

}  // namespace
}  // namespace blendcore
