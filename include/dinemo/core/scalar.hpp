#pragma once
/// \file
/// Scalar helpers that work for float, double and ceres::Jet without including Ceres.

#include <type_traits>

namespace dinemo {

/// The value part of a scalar as double: x itself for arithmetic types, the (recursive) `.a`
/// member for dual numbers such as ceres::Jet. Used for checks and reports, never for derivatives.
template <typename T>
[[nodiscard]] constexpr double ToDouble(const T& x) {
  if constexpr (std::is_arithmetic_v<T>) {
    return static_cast<double>(x);
  } else {
    static_assert(requires { x.a; }, "ToDouble: Scalar is neither arithmetic nor Jet-like");
    return ToDouble(x.a);
  }
}

}  // namespace dinemo
