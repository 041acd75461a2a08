#include "blendcore/io/validation.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <stdexcept>

namespace blendcore {

std::string shape_string(Index rows, Index cols) {
  std::ostringstream out;
  out << "(" << rows << ", " << cols << ")";
  return out.str();
}

void validate_vertex_shape(const VerticesRef& V, const char* name) {
  if (V.cols() != 3 || V.rows() < 1) {
    throw std::invalid_argument(std::string(name) + " must have shape (n, 3) with n >= 1, got " +
                                shape_string(V.rows(), V.cols()));
  }
}

void validate_vertices(const VerticesRef& V, const char* name) {
  validate_vertex_shape(V, name);
  // A fast sweep first (an OR over the exponent bits, which vectorizes); only if it finds a
  // non-finite value is the array searched again for the first one, to name it.
  const auto non_finite = [](double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    return ((bits >> 52) & 0x7ff) == 0x7ff;  // exponent all ones: inf or NaN
  };
  bool any = false;
  if (V.rowStride() == 3) {
    const double* p = V.data();
    for (Index i = 0; i < 3 * V.rows(); ++i) any |= non_finite(p[i]);
  } else {
    for (Index i = 0; i < V.rows(); ++i) {
      const double* p = V.data() + i * V.rowStride();
      any |= non_finite(p[0]) | non_finite(p[1]) | non_finite(p[2]);
    }
  }
  if (!any) return;
  for (Index i = 0; i < V.rows(); ++i) {
    for (Index k = 0; k < 3; ++k) {
      if (!std::isfinite(V(i, k))) {
        std::ostringstream out;
        out << name << " has a non-finite coordinate (" << V(i, k) << ") at vertex " << i
            << ", axis " << k;
        throw std::invalid_argument(out.str());
      }
    }
  }
}

void validate_faces(const FacesRef& F, Index vertex_count, const char* name) {
  if (F.cols() != 3 || F.rows() < 1) {
    throw std::invalid_argument(std::string(name) +
                                " must have shape (m, 3) with m >= 1 (triangles), got " +
                                shape_string(F.rows(), F.cols()));
  }
  for (Index f = 0; f < F.rows(); ++f) {
    for (Index k = 0; k < 3; ++k) {
      const int index = F(f, k);
      if (index < 0 || index >= vertex_count) {
        std::ostringstream out;
        out << name << " has vertex index " << index << " at face " << f
            << ", which is out of range [0, " << vertex_count << ")";
        throw std::invalid_argument(out.str());
      }
    }
  }
}

void validate_nondegenerate(const VerticesRef& V, const FacesRef& F, const char* faces_name) {
  Index degenerate_count = 0;
  Index first_degenerate = -1;
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector3d a = V.row(F(f, 0));
    const Eigen::RowVector3d b = V.row(F(f, 1));
    const Eigen::RowVector3d c = V.row(F(f, 2));
    const double double_area = (b - a).cross(c - a).norm();
    const double longest_squared =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    // Also catches repeated indices (a == b gives zero area).
    if (!(double_area > 1e-12 * longest_squared) || longest_squared == 0.0) {
      if (degenerate_count == 0) first_degenerate = f;
      ++degenerate_count;
    }
  }
  if (degenerate_count > 0) {
    std::ostringstream out;
    out << faces_name << " has " << degenerate_count
        << " degenerate (zero-area) triangle(s), the first at face " << first_degenerate << " ["
        << F(first_degenerate, 0) << ", " << F(first_degenerate, 1) << ", "
        << F(first_degenerate, 2)
        << "]; the gradient operator is undefined there: remove or repair them";
    throw std::invalid_argument(out.str());
  }
}

void validate_mesh(const VerticesRef& V, const FacesRef& F, const char* vertices_name,
                   const char* faces_name) {
  validate_vertices(V, vertices_name);
  validate_faces(F, V.rows(), faces_name);
  validate_nondegenerate(V, F, faces_name);
}

void validate_shape_list(const std::vector<Eigen::MatrixXd>& shapes, Index expected_rows,
                         const char* name) {
  if (shapes.empty()) return;
  const Index rows = expected_rows >= 0 ? expected_rows : shapes.front().rows();
  for (size_t k = 0; k < shapes.size(); ++k) {
    const Eigen::MatrixXd& shape = shapes[k];
    if (shape.rows() != rows || shape.cols() != 3) {
      std::ostringstream out;
      out << name << "[" << k << "] must have shape " << shape_string(rows, 3)
          << (expected_rows >= 0 ? "" : std::string(" like ") + name + "[0]") << ", got "
          << shape_string(shape.rows(), shape.cols());
      throw std::invalid_argument(out.str());
    }
  }
}

void validate_lambda(double lam, const char* name) {
  if (!std::isfinite(lam) || !(lam > 0.0)) {
    std::ostringstream out;
    out << name << " must be finite and > 0, got " << lam;
    throw std::invalid_argument(out.str());
  }
}

}  // namespace blendcore
