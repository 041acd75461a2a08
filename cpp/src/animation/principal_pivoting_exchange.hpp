#pragma once
// Block principal pivoting's exchange rule, shared by the box-constrained least-squares solvers
// of one frame (bounded_least_squares.cpp) and of a whole take (symmetric_smoothing.cpp).
// Private to the library: not installed.

#include <Eigen/Core>
#include <vector>

namespace blendcore {

/// Which unknowns change sides after a free-block solve (Júdice & Pires 1994; Kim & Park 2011
/// for NNLS). Every unknown that breaks its condition (a free one outside the box, a held one
/// whose gradient points into it) changes sides at once while that sets a new lowest count of
/// such unknowns, or within `kFullExchangeTries` steps of the last new lowest; after that, only
/// the last of them changes (Murty's rule, which ends), until a new lowest count is reached.
class PrincipalPivotingExchange {
 public:
  /// `unknowns`: how many unknowns the partition has (no count of wrong ones can exceed it).
  explicit PrincipalPivotingExchange(Eigen::Index unknowns) : lowest_(unknowns + 1) {}

  /// Changes the sides of the unknowns in `wrong` (in ascending order, non-empty) by calling
  /// `flip(u)` for each one the rule picks.
  template <class Flip>
  void exchange(const std::vector<Eigen::Index>& wrong, Flip&& flip) {
    const auto count = static_cast<Eigen::Index>(wrong.size());
    if (count < lowest_) {
      lowest_ = count;
      tries_ = kFullExchangeTries;
      for (Eigen::Index u : wrong) flip(u);
    } else if (tries_ > 0) {
      --tries_;
      for (Eigen::Index u : wrong) flip(u);
    } else {
      flip(wrong.back());
    }
  }

 private:
  static constexpr int kFullExchangeTries = 3;
  Eigen::Index lowest_;
  int tries_ = kFullExchangeTries;
};

}  // namespace blendcore
