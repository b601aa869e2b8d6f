#pragma once
/// \file
/// The one exception type of dinemo, and the checks that raise it.
///
/// Every malformed input (bad file, NaN, wrong shape, out-of-range option) ends in a `dinemo::Error`
/// whose message names the source (file, option, argument) and what was wrong with it.

#include <cstdio>
#include <initializer_list>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

namespace dinemo {

/// Raised for every invalid input or failed precondition that a caller can cause.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

namespace detail {
/// One part of an error message, formatted as `operator<<` on a default std::ostream formats it.
/// A part only refers to its argument (which lives until the end of the check's full expression)
/// and is formatted inside FailWith: the checks build thousands of messages, and formatting at
/// each call site, or an instance per argument list, was a large share of a header-only
/// consumer's code (docs/benchmarks.md). Types other than text, characters and numbers are
/// formatted by an ostringstream, one instance per type.
class MessagePart {
 public:
  MessagePart(const char* s) : kind_(Kind::kText), text_(s ? s : "(null)") {}
  MessagePart(std::string_view s) : kind_(Kind::kText), text_(s) {}
  MessagePart(const std::string& s) : kind_(Kind::kText), text_(s) {}
  MessagePart(char c) : kind_(Kind::kChar), signed_(c) {}
  MessagePart(signed char c) : kind_(Kind::kChar), signed_(c) {}
  MessagePart(unsigned char c) : kind_(Kind::kChar), signed_(static_cast<char>(c)) {}
  MessagePart(bool b) : kind_(Kind::kSigned), signed_(b ? 1 : 0) {}
  MessagePart(int v) : kind_(Kind::kSigned), signed_(v) {}
  MessagePart(long v) : kind_(Kind::kSigned), signed_(v) {}
  MessagePart(long long v) : kind_(Kind::kSigned), signed_(v) {}
  MessagePart(unsigned v) : kind_(Kind::kUnsigned), unsigned_(v) {}
  MessagePart(unsigned long v) : kind_(Kind::kUnsigned), unsigned_(v) {}
  MessagePart(unsigned long long v) : kind_(Kind::kUnsigned), unsigned_(v) {}
  MessagePart(double v) : kind_(Kind::kDouble), double_(v) {}
  MessagePart(float v) : kind_(Kind::kDouble), double_(static_cast<double>(v)) {}
  template <typename T>
    requires(!std::is_arithmetic_v<T> && !std::is_function_v<T> && !std::is_convertible_v<const T&, std::string_view>)
  MessagePart(const T& v) : kind_(Kind::kOther), other_{&v, &FormatOther<T>} {}

  /// Appends the part to `out`.
  void AppendTo(std::string& out) const {
    switch (kind_) {
      case Kind::kText: out += text_; break;
      case Kind::kChar: out += static_cast<char>(signed_); break;
      case Kind::kSigned: out += std::to_string(signed_); break;
      case Kind::kUnsigned: out += std::to_string(unsigned_); break;
      case Kind::kDouble: {
        char buf[32];  // std::ostream's default: %g, precision 6
        const int n = std::snprintf(buf, sizeof buf, "%g", double_);
        if (n > 0) out.append(buf, static_cast<std::size_t>(n));
        break;
      }
      case Kind::kOther: other_.format(other_.object, out); break;
    }
  }

 private:
  enum class Kind : unsigned char { kText, kChar, kSigned, kUnsigned, kDouble, kOther };
  struct Other {
    const void* object;
    void (*format)(const void*, std::string&);
  };
  template <typename T>
  static void FormatOther(const void* object, std::string& out) {
    std::ostringstream os;
    os << *static_cast<const T*>(object);
    out += os.str();
  }
  Kind kind_;
  union {
    std::string_view text_;
    long long signed_;
    unsigned long long unsigned_;
    double double_;
    Other other_;
  };
};

/// The parts concatenated.
[[nodiscard]] inline std::string JoinMessage(std::initializer_list<MessagePart> parts) {
  std::string out;
  for (const MessagePart& p : parts) p.AppendTo(out);
  return out;
}

/// Throws `dinemo::Error` of the parts joined (what DINEMO_CHECK calls). Kept out of line at the
/// call sites where the compiler allows: it runs only on failure.
#if defined(__GNUC__)
[[gnu::cold, gnu::noinline]]
#endif
[[noreturn]] inline void FailWith(std::initializer_list<MessagePart> parts) {
  throw Error(JoinMessage(parts));
}

/// Concatenates all arguments as operator<< would.
template <typename... Args>
[[nodiscard]] std::string StrCat(const Args&... args) {
  return JoinMessage({MessagePart(args)...});
}
}  // namespace detail

/// Throws `dinemo::Error` built from the arguments.
template <typename... Args>
[[noreturn]] void Fail(const Args&... args) {
  detail::FailWith({detail::MessagePart(args)...});
}

}  // namespace dinemo

/// DINEMO_CHECK(cond, parts...): throw dinemo::Error(parts...) when cond is false.
/// A macro so the condition is evaluated once and the message is only built on failure.
#define DINEMO_CHECK(cond, ...)                    \
  do {                                             \
    if (!(cond)) {                                 \
      ::dinemo::detail::FailWith({__VA_ARGS__});   \
    }                                              \
  } while (false)
