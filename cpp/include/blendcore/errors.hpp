// blendcore/errors.hpp — the exceptions blendcore throws.
//
// Bad arguments (shapes, NaN, index ranges, degenerate triangles, parameter values) are
// std::invalid_argument with a message that names the argument and the problem; the
// Python bindings turn them into ValueError. File problems have their own types so that
// callers (and the bindings) can tell "no such file" from "the file is not a mesh".
#pragma once

#include <stdexcept>
#include <string>

namespace blendcore {

/// A mesh file that does not exist or cannot be opened. Python: FileNotFoundError / OSError.
class FileNotFoundError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A file that exists but does not hold a mesh blendcore can read (or cannot be written).
/// Derives from std::invalid_argument: the file is bad input. Python: ValueError.
class MeshFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A numerical failure that is not the caller's fault, e.g. a factorization that did
/// not succeed. Python: RuntimeError.
class NumericalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace blendcore
