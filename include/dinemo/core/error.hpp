#pragma once
/// \file
/// The one exception type of dinemo, and the checks that raise it.
///
/// Every malformed input (bad file, NaN, wrong shape, out-of-range option) ends in a `dinemo::Error`
/// whose message names the source (file, option, argument) and what was wrong with it.

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace dinemo {

/// Raised for every invalid input or failed precondition that a caller can cause.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

namespace detail {
/// Concatenates all arguments with operator<< (used by the check macros; keeps call sites short).
template <typename... Args>
[[nodiscard]] std::string StrCat(Args&&... args) {
  std::ostringstream os;
  (os << ... << std::forward<Args>(args));
  return os.str();
}
}  // namespace detail

/// Throws `dinemo::Error` built from the arguments.
template <typename... Args>
[[noreturn]] void Fail(Args&&... args) {
  throw Error(detail::StrCat(std::forward<Args>(args)...));
}

}  // namespace dinemo

/// DINEMO_CHECK(cond, parts...): throw dinemo::Error(parts...) when cond is false.
/// A macro so the condition is evaluated once and the message is only built on failure.
#define DINEMO_CHECK(cond, ...)        \
  do {                                 \
    if (!(cond)) {                     \
      ::dinemo::Fail(__VA_ARGS__);     \
    }                                  \
  } while (false)
