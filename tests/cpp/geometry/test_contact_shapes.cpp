// Tests for blendcore/geometry/contact_shapes.hpp: pair counts against a brute-force count on
// plates built in code, components kept apart, thread independence, bad input.
#include <gtest/gtest.h>

#include <limits>

#include "blendcore/geometry/contact_shapes.hpp"
#include "expect_invalid.hpp"
#include "test_meshes.hpp"

using namespace blendcore;
using blendcore::test_support::expect_invalid;

namespace {

struct TwoPlates {
  Vertices neutral;
  Faces F_apart;   // two plates, two components
  Faces F_joined;  // the same with one triangle joining them: one component
  Vertices press;  // a target that brings the plates within 0.01 of each other
};

TwoPlates two_plates() {
  const test_meshes::Mesh plate = test_meshes::grid(5, 6, 100.0, 80.0);
  const Index n = plate.V.rows();
  TwoPlates p;
  p.neutral.resize(2 * n, 3);
  p.neutral << plate.V, plate.V.rowwise() + Eigen::RowVector3d(0.0, 0.0, 20.0);
  p.press.resize(2 * n, 3);
  p.press << plate.V, plate.V.rowwise() + Eigen::RowVector3d(0.0, 0.0, 0.01);
  p.F_apart.resize(2 * plate.F.rows(), 3);
  p.F_apart << plate.F, plate.F.array() + static_cast<int>(n);
  p.F_joined.resize(p.F_apart.rows() + 1, 3);
  p.F_joined << p.F_apart, Eigen::RowVector3i(0, static_cast<int>(n), 1);
  return p;
}

Index brute_force(const Vertices& neutral, const Vertices& target, double close, double apart) {
  Index count = 0;
  for (Index i = 0; i < neutral.rows(); ++i) {
    for (Index j = i + 1; j < neutral.rows(); ++j) {
      if ((target.row(i) - target.row(j)).norm() <= close && (neutral.row(i) - neutral.row(j)).norm() >= apart) {
        ++count;
      }
    }
  }
  return count;
}

}  // namespace

TEST(ContactShapes, CountsEveryPairOfOneSurface) {
  const TwoPlates p = two_plates();
  const Index n = p.neutral.rows() / 2;
  // Joined, every vertex of the lower plate meets the one above it (and only it: the grid's
  // spacing is 20 and 16, far beyond close).
  EXPECT_EQ(contact_pair_counts(p.neutral, p.F_joined, p.press, 1, 0.1, 5.0)[0], n);
  EXPECT_EQ(brute_force(p.neutral, p.press, 0.1, 5.0), n);
  // Apart, the plates are two components: no contact.
  EXPECT_EQ(contact_pair_counts(p.neutral, p.F_apart, p.press, 1, 0.1, 5.0)[0], 0);
}

TEST(ContactShapes, MatchesBruteForceAtManyThresholds) {
  const test_meshes::Mesh wavy = test_meshes::grid(12, 13, 1.0, 1.0, 0.3);
  // A target that folds the sheet in half at x = 0.5: the right half lies 0.01 above the left.
  Vertices folded = wavy.V;
  for (Index i = 0; i < folded.rows(); ++i) {
    if (wavy.V(i, 0) > 0.5) {
      folded(i, 0) = 1.0 - wavy.V(i, 0);
      folded(i, 2) = wavy.V(i, 2) + 0.01;
    }
  }
  Index total = 0;
  for (double close : {0.02, 0.05, 0.09, 0.2}) {
    for (double apart : {0.1, 0.25, 0.5}) {
      if (apart <= close) continue;
      const Index want = brute_force(wavy.V, folded, close, apart);
      EXPECT_EQ(contact_pair_counts(wavy.V, wavy.F, folded, 1, close, apart)[0], want)
          << "close " << close << " apart " << apart;
      total += want;
    }
  }
  EXPECT_GT(total, 100);  // the fold makes many pairs: the comparison is not between zeros
}

TEST(ContactShapes, ManyTargetsDoNotDependOnThreads) {
  const TwoPlates p = two_plates();
  const Index n = p.neutral.rows();
  Vertices stack(4 * n, 3);
  for (int k = 0; k < 4; ++k) {
    stack.middleRows(k * n, n) = p.neutral + (p.press - p.neutral) * (0.25 * (k + 1));
  }
  const std::vector<Index> one = contact_pair_counts(p.neutral, p.F_joined, stack, 4, 0.1, 5.0, 1);
  EXPECT_EQ(one, contact_pair_counts(p.neutral, p.F_joined, stack, 4, 0.1, 5.0, 3));
  EXPECT_EQ(one[3], n / 2);  // only the full press closes the gap
  EXPECT_EQ(one[0], 0);
}

TEST(ContactShapes, BadInput) {
  const TwoPlates p = two_plates();
  expect_invalid([&] { contact_pair_counts(p.neutral, p.F_joined, p.press, 2, 0.1, 5.0); }, "targets must be 2");
  expect_invalid([&] { contact_pair_counts(p.neutral, p.F_joined, p.press, 1, 5.0, 0.1); }, "close and apart");
  expect_invalid([&] { contact_pair_counts(p.neutral, p.F_joined, p.press, 1, 0.0, 0.1); }, "close and apart");
  Vertices bad = p.press;
  bad(3, 1) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid([&] { contact_pair_counts(p.neutral, p.F_joined, bad, 1, 0.1, 5.0); }, "targets[0] has non-finite");
  Faces out_of_range = p.F_joined;
  out_of_range(0, 0) = static_cast<int>(p.neutral.rows());
  expect_invalid([&] { contact_pair_counts(p.neutral, out_of_range, p.press, 1, 0.1, 5.0); }, "F");
  expect_invalid([&] { contact_pair_counts(p.neutral, p.F_joined, p.press, 1, 1e-300, 5.0); }, "too small");
}
