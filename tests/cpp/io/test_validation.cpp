#include <blendcore/io/validation.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

using namespace blendcore;

namespace {

using test_support::expect_invalid;

}  // namespace

TEST(Validation, AcceptsGoodMeshesInEveryLayout) {
  const auto mesh = test_meshes::grid(3, 4, 1.0, 1.0, 0.2);
  EXPECT_NO_THROW(validate_mesh(mesh.V, mesh.F, "V", "F"));
  const Eigen::MatrixXd column_major = mesh.V;
  const Eigen::MatrixXi column_major_faces = mesh.F;
  EXPECT_NO_THROW(validate_mesh(column_major, column_major_faces, "V", "F"));
}

TEST(Validation, NamesShapeProblems) {
  const auto mesh = test_meshes::grid(2, 2);
  const Eigen::MatrixXd two_columns = mesh.V.leftCols(2);
  expect_invalid([&] { validate_vertices(two_columns, "source_V"); },
                 "source_V must have shape (n, 3) with n >= 1, got (9, 2)");
  expect_invalid([&] { validate_vertices(Eigen::MatrixXd(0, 3), "V"); }, "got (0, 3)");
  const Eigen::MatrixXi four_columns = Eigen::MatrixXi::Zero(2, 4);
  expect_invalid([&] { validate_faces(four_columns, 9, "F"); }, "F must have shape (m, 3)");
}

TEST(Validation, NamesNonFiniteCoordinates) {
  auto mesh = test_meshes::grid(2, 2);
  mesh.V(5, 2) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid([&] { validate_vertices(mesh.V, "V"); }, "V has a non-finite coordinate");
  expect_invalid([&] { validate_vertices(mesh.V, "V"); }, "at vertex 5, axis 2");
  mesh.V(5, 2) = std::numeric_limits<double>::infinity();
  expect_invalid([&] { validate_vertices(mesh.V, "V"); }, "(inf) at vertex 5");
}

TEST(Validation, NamesBadIndices) {
  auto mesh = test_meshes::grid(2, 2);
  mesh.F(3, 1) = 9;
  expect_invalid([&] { validate_faces(mesh.F, 9, "F"); },
                 "F has vertex index 9 at face 3, which is out of range [0, 9)");
  mesh.F(3, 1) = -2;
  expect_invalid([&] { validate_faces(mesh.F, 9, "F"); }, "vertex index -2 at face 3");
}

TEST(Validation, RejectsDegenerateTriangles) {
  auto mesh = test_meshes::grid(2, 2);
  // Move corner 2 of face 4 onto the midpoint of its other two corners: zero area.
  mesh.V.row(mesh.F(4, 2)) = 0.5 * (mesh.V.row(mesh.F(4, 0)) + mesh.V.row(mesh.F(4, 1)));
  expect_invalid([&] { validate_mesh(mesh.V, mesh.F, "V", "F"); }, "degenerate (zero-area)");
  auto repeated = test_meshes::grid(2, 2);
  repeated.F.row(0) << 1, 1, 2;
  expect_invalid([&] { validate_mesh(repeated.V, repeated.F, "V", "F"); }, "the first at face 0");
}

TEST(Validation, ShapeListsNameTheBadShape) {
  std::vector<Eigen::MatrixXd> shapes(3, Eigen::MatrixXd::Zero(5, 3));
  EXPECT_NO_THROW(validate_shape_list(shapes, 5, "references"));
  EXPECT_NO_THROW(validate_shape_list(shapes, -1, "references"));
  EXPECT_NO_THROW(validate_shape_list({}, 5, "references"));
  shapes[2] = Eigen::MatrixXd::Zero(5, 2);
  expect_invalid([&] { validate_shape_list(shapes, 5, "references"); },
                 "references[2] must have shape (5, 3), got (5, 2)");
  shapes[2] = Eigen::MatrixXd::Zero(4, 3);
  expect_invalid([&] { validate_shape_list(shapes, -1, "references"); },
                 "references[2] must have shape (5, 3) like references[0], got (4, 3)");
  expect_invalid([&] { validate_shape_list(shapes, 6, "keys"); }, "keys[0] must have shape (6, 3)");
}

TEST(Validation, Lambda) {
  EXPECT_NO_THROW(validate_lambda(1e-6, "lam"));
  expect_invalid([] { validate_lambda(0.0, "lam"); }, "lam must be finite and > 0, got 0");
  expect_invalid([] { validate_lambda(-3.0, "lam"); }, "got -3");
  expect_invalid([] { validate_lambda(std::nan(""), "lam"); }, "lam must be finite");
  expect_invalid([] { validate_lambda(INFINITY, "lam"); }, "lam must be finite");
}
