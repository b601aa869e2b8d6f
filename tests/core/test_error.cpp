// core/error.hpp: the messages of DINEMO_CHECK and Fail against std::ostringstream, their naive
// twin (what operator<< on a default stream writes for the same arguments).
#include <catch2/catch.hpp>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>

#include "dinemo/core/error.hpp"

namespace {
template <typename... Args>
std::string Streamed(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}

template <typename... Args>
std::string CheckMessage(const Args&... args) {
  try {
    DINEMO_CHECK(false, args...);
  } catch (const dinemo::Error& e) {
    return e.what();
  }
  return "(no throw)";
}

enum Unscoped { kUnscopedTwo = 2 };
}  // namespace

TEST_CASE("error messages are formatted as operator<< formats them", "[core][error]") {
  const std::string s = "text";
  const std::string_view sv = "view";
  const std::filesystem::path path = "dir/file name.obj";
  const double values[] = {0.0, -0.0, 1.0, 0.1, 1.0 / 3.0, 123456.0, 1234567.0, 1e-5, 2.5e300, -7.25,
                           std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()};
  for (const double v : values) {
    INFO(v);
    CHECK(dinemo::detail::StrCat(v) == Streamed(v));
    CHECK(dinemo::detail::StrCat(static_cast<float>(v)) == Streamed(static_cast<float>(v)));
  }
  CHECK(dinemo::detail::StrCat("a", 'b', s, sv, 42, -7L, 3u, std::size_t{18446744073709551615u}, true, false) ==
        Streamed("a", 'b', s, sv, 42, -7L, 3u, std::size_t{18446744073709551615u}, true, false));
  CHECK(dinemo::detail::StrCat(std::numeric_limits<long long>::min(), std::int8_t{65}, std::uint8_t{66},
                               short{-3}, static_cast<unsigned short>(9)) ==
        Streamed(std::numeric_limits<long long>::min(), std::int8_t{65}, std::uint8_t{66}, short{-3},
                 static_cast<unsigned short>(9)));
  // Other types go through operator<< itself: a path is quoted, an unscoped enum is its value.
  CHECK(dinemo::detail::StrCat("file ", path, " kind ", kUnscopedTwo) == Streamed("file ", path, " kind ", kUnscopedTwo));
  CHECK(dinemo::detail::StrCat() == "");
}

TEST_CASE("DINEMO_CHECK and Fail throw the joined message, built only on failure", "[core][error]") {
  CHECK(CheckMessage("load: ", std::filesystem::path("a.json"), " field 'x' is ", 1.5, ", want > ", 2) ==
        Streamed("load: ", std::filesystem::path("a.json"), " field 'x' is ", 1.5, ", want > ", 2));
  CHECK_THROWS_WITH(dinemo::Fail("n = ", 3, " of ", std::string("four")), "n = 3 of four");
  int evaluated = 0;
  const auto part = [&] {
    ++evaluated;
    return std::string("expensive");
  };
  DINEMO_CHECK(true, "never ", part());
  CHECK(evaluated == 0);
  const auto failing = [&] { DINEMO_CHECK(1 + 1 == 3, "built ", part()); };
  CHECK_THROWS_WITH(failing(), "built expensive");
  CHECK(evaluated == 1);
}
