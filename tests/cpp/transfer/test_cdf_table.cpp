#include <blendcore/transfer/cdf_table.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

using namespace blendcore;

namespace {

Vertices random_points(Index n, unsigned seed, double scale = 1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, scale);
  Vertices V(n, 3);
  for (Index i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) V(i, k) = normal(rng);
  return V;
}

}  // namespace

TEST(CdfTable, EqualCountsGiveTheExactRankMapping) {
  const Vertices source = random_points(300, 1);
  const Vertices reference = random_points(300, 2, 5.0);
  const Vertices f = cdf_transfer(source, reference);
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<Index> order(300);
    std::iota(order.begin(), order.end(), Index(0));
    std::sort(order.begin(), order.end(),
              [&](Index a, Index b) { return source(a, axis) < source(b, axis); });
    std::vector<double> sorted_reference(300);
    for (Index i = 0; i < 300; ++i) sorted_reference[i] = reference(i, axis);
    std::sort(sorted_reference.begin(), sorted_reference.end());
    for (Index r = 0; r < 300; ++r) EXPECT_EQ(f(order[r], axis), sorted_reference[r]);
  }
}

TEST(CdfTable, SelfTransferIsTheIdentity) {
  const Vertices V = random_points(1001, 3);
  const Vertices f = cdf_transfer(V, V);
  EXPECT_EQ((f - V).cwiseAbs().maxCoeff(), 0.0);
}

TEST(CdfTable, HandComputedDifferentCounts) {
  Vertices source(3, 3), reference(2, 3);
  source << 3, 0, 0, 1, 0, 0, 2, 0, 0;
  reference << 10, 0, 0, 30, 0, 0;
  const Vertices f = cdf_transfer(source, reference);
  EXPECT_DOUBLE_EQ(f(0, 0), 30.0);
  EXPECT_DOUBLE_EQ(f(1, 0), 10.0);
  EXPECT_DOUBLE_EQ(f(2, 0), 20.0);
}

TEST(CdfTable, TiesShareTheirMeanRank) {
  Vertices V(4, 3);
  V << 0, 5, 5, 1, 5, 5, 1, 5, 5, 2, 5, 5;
  const CdfTable table(V);
  EXPECT_DOUBLE_EQ(table.mid_ranks()(1, 0), 1.5);
  EXPECT_DOUBLE_EQ(table.mid_ranks()(2, 0), 1.5);
  EXPECT_DOUBLE_EQ(table.levels()(1, 0), 0.5);
  EXPECT_DOUBLE_EQ(table.levels()(0, 1), 0.5);  // all tied: the median level
  EXPECT_DOUBLE_EQ(table.cdf(0, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(table.cdf(0, -1.0), 0.0);
  EXPECT_DOUBLE_EQ(table.cdf(0, 9.0), 1.0);
}

TEST(CdfTable, QuantileIsMonotoneClampedAndInterpolates) {
  const Vertices V = random_points(57, 4);
  const CdfTable table(V);
  for (int axis = 0; axis < 3; ++axis) {
    EXPECT_EQ(table.quantile(axis, 0.0), table.sorted()(0, axis));
    EXPECT_EQ(table.quantile(axis, -1.0), table.sorted()(0, axis));
    EXPECT_EQ(table.quantile(axis, 1.0), table.sorted()(56, axis));
    EXPECT_EQ(table.quantile(axis, 2.0), table.sorted()(56, axis));
    double previous = -1e300;
    for (int i = 0; i <= 1000; ++i) {
      const double q = table.quantile(axis, i / 1000.0);
      EXPECT_GE(q, previous);
      previous = q;
    }
    // Halfway between entries 10 and 11: position 10.5 -> level 11/57.
    EXPECT_NEAR(table.quantile(axis, 11.0 / 57.0),
                0.5 * (table.sorted()(10, axis) + table.sorted()(11, axis)), 1e-12);
  }
}

TEST(CdfTable, RejectsBadInput) {
  EXPECT_THROW(CdfTable(Eigen::MatrixXd(0, 3)), std::invalid_argument);
  EXPECT_THROW(cdf_transfer(Eigen::MatrixXd::Zero(4, 2), Eigen::MatrixXd::Zero(4, 3)),
               std::invalid_argument);
}
