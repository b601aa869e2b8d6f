#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using dinemo::io::WriteFileAtomic;

namespace {
std::size_t FilesIn(const fs::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}
}  // namespace

TEST_CASE("WriteFileAtomic writes, overwrites and leaves no temporary", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("atomic_ok");
  const auto p = dir / "a.txt";
  WriteFileAtomic(p, std::string_view("first"));
  CHECK(dinemo::test::ReadAll(p) == "first");
  WriteFileAtomic(p, std::string_view("second, longer"));
  CHECK(dinemo::test::ReadAll(p) == "second, longer");
  WriteFileAtomic(dir / "empty.bin", std::string_view());
  CHECK(fs::file_size(dir / "empty.bin") == 0);
  CHECK(FilesIn(dir) == 2);
  CHECK(dinemo::io::ReadFileText(p) == "second, longer");
}

TEST_CASE("WriteFileAtomic keeps the old file when the writer fails", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("atomic_fail");
  const auto p = dir / "keep.txt";
  WriteFileAtomic(p, std::string_view("old"));
  auto failing = [](const fs::path& tmp) {
    dinemo::test::WriteText(tmp, "half");
    throw std::runtime_error("disk full (simulated)");
  };
  CHECK_THROWS_AS(WriteFileAtomic(p, failing), dinemo::Error);
  CHECK(dinemo::test::ReadAll(p) == "old");
  CHECK(FilesIn(dir) == 1);  // the temporary is gone
  // A writer that creates nothing is an error too.
  CHECK_THROWS_AS(WriteFileAtomic(dir / "none.txt", [](const fs::path&) {}), dinemo::Error);
  CHECK(FilesIn(dir) == 1);
}

TEST_CASE("WriteFileAtomic and ReadFileBytes name the file in errors", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("atomic_err");
  try {
    WriteFileAtomic(dir / "no_such_folder" / "x.txt", std::string_view("x"));
    FAIL("expected an error");
  } catch (const dinemo::Error& e) {
    CHECK_THAT(e.what(), Catch::Contains("no_such_folder"));
  }
  CHECK_THROWS_WITH(dinemo::io::ReadFileBytes(dir / "missing.bin"), Catch::Contains("missing.bin"));
  WriteFileAtomic(dir / "big.bin", std::string(100, 'x'));
  CHECK_THROWS_WITH(dinemo::io::ReadFileBytes(dir / "big.bin", 10), Catch::Contains("limit"));
}

TEST_CASE("WriteFileAtomic refuses to replace a symbolic link or a FIFO", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("atomic_nonregular");
  dinemo::test::WriteText(dir / "target.txt", "keep");
  std::error_code ec;
  fs::create_symlink(dir / "target.txt", dir / "link.txt", ec);
  REQUIRE_FALSE(ec);
  CHECK_THROWS_WITH(dinemo::io::WriteFileAtomic(dir / "link.txt", "new"),
                    Catch::Contains("link.txt") && Catch::Contains("a symbolic link"));
  CHECK(fs::is_symlink(dir / "link.txt"));
  CHECK(dinemo::io::ReadFileText(dir / "target.txt") == "keep");
  REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
  CHECK_THROWS_WITH(dinemo::io::WriteFileAtomic(dir / "fifo", "new"), Catch::Contains("a device, FIFO or socket"));
  CHECK(fs::is_fifo(dir / "fifo"));
  // Nothing is left behind in the folder.
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  CHECK(files == 3);
}

TEST_CASE("CheckOutputFile accepts what WriteFileAtomic can write and names what it cannot", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("check_output");
  CHECK_NOTHROW(dinemo::io::CheckOutputFile(dir / "new.txt", "--out"));
  CHECK_NOTHROW(dinemo::io::CheckOutputFile(dir / "a" / "b" / "new.txt", "--out"));  // folders created later
  dinemo::test::WriteText(dir / "old.txt", "x");
  CHECK_NOTHROW(dinemo::io::CheckOutputFile(dir / "old.txt", "--out"));
  CHECK_THROWS_WITH(dinemo::io::CheckOutputFile(dir, "--out"), Catch::Contains("--out") && Catch::Contains("is a folder"));
  REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
  CHECK_THROWS_WITH(dinemo::io::CheckOutputFile(dir / "fifo", "--out"), Catch::Contains("not a regular file"));
  CHECK_THROWS_WITH(dinemo::io::CheckOutputFile(dir / "old.txt" / "x.txt", "--out"),
                    Catch::Contains("is a file, not a folder"));
}

TEST_CASE("inputs that are not regular files are named for what they are", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("check_input");
  dinemo::test::WriteText(dir / "a.off", "OFF\n0 0 0\n");
  CHECK_NOTHROW(dinemo::io::CheckInputFile(dir / "a.off"));
  CHECK_THROWS_WITH(dinemo::io::CheckInputFile(dir / "missing.off"), Catch::Contains("missing.off: no such file"));
  CHECK_THROWS_WITH(dinemo::io::CheckInputFile(dir), Catch::Contains("is a folder, not a file"));
  REQUIRE(::mkfifo((dir / "fifo.off").c_str(), 0600) == 0);
  // A FIFO would block the reader; it is refused before it is opened ("no such file" before).
  CHECK_THROWS_WITH(dinemo::io::ReadFileText(dir / "fifo.off"), Catch::Contains("fifo.off: is not a regular file"));
  // An empty mesh parses, but nothing can use it: the reader names it.
  CHECK_THROWS_WITH(dinemo::io::ReadMesh(dir / "a.off"), Catch::Contains("a.off: the mesh has no vertices"));
}

TEST_CASE("an output folder is new or empty, or replaced on request when it is the command's own", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("output_folder");
  CHECK_NOTHROW(dinemo::io::PrepareOutputFolder(dir / "new", false, "--out", {"annotations.jsonl"}));
  CHECK(std::filesystem::is_directory(dir / "new"));
  CHECK_NOTHROW(dinemo::io::PrepareOutputFolder(dir / "new", false, "--out", {"annotations.jsonl"}));  // empty
  dinemo::test::WriteText(dir / "new" / "annotations.jsonl", "{}\n");
  dinemo::test::WriteText(dir / "new" / "stale.png", "x");
  CHECK_THROWS_WITH(dinemo::io::PrepareOutputFolder(dir / "new", false, "synth-cars --out", {"annotations.jsonl"}),
                    Catch::Contains("synth-cars --out") && Catch::Contains("is not empty") && Catch::Contains("--force"));
  // Replacing removes the stale files with the rest.
  CHECK_NOTHROW(dinemo::io::PrepareOutputFolder(dir / "new", true, "--out", {"annotations.jsonl"}));
  CHECK(std::filesystem::is_empty(dir / "new"));
  // A folder that is not the command's output is never deleted, even with --force.
  std::filesystem::create_directories(dir / "mine");
  dinemo::test::WriteText(dir / "mine" / "thesis.tex", "x");
  CHECK_THROWS_WITH(dinemo::io::PrepareOutputFolder(dir / "mine", true, "--out", {"annotations.jsonl"}),
                    Catch::Contains("holds none of the files"));
  CHECK(std::filesystem::exists(dir / "mine" / "thesis.tex"));
  CHECK_THROWS_WITH(dinemo::io::PrepareOutputFolder(dir / "mine" / "thesis.tex", true, "--out", {"x"}),
                    Catch::Contains("is a file, not a folder"));
}

TEST_CASE("CheckOutputFolder changes nothing; a marker may be a pattern", "[io][atomic]") {
  namespace fs = std::filesystem;
  const auto dir = dinemo::test::ScratchDir("check_output_folder");
  CHECK_NOTHROW(dinemo::io::CheckOutputFolder(dir / "a" / "b", false, "--out", {"x"}));
  CHECK_FALSE(fs::exists(dir / "a"));  // only checked, not created
  fs::create_directories(dir / "pictures");
  dinemo::test::WriteText(dir / "pictures" / "pose_0001.png", "x");
  CHECK_THROWS_WITH(dinemo::io::CheckOutputFolder(dir / "pictures", false, "overlay --out", {"pose_*.png"}),
                    Catch::Contains("overlay --out: ") && Catch::Contains("is not empty"));
  CHECK_NOTHROW(dinemo::io::CheckOutputFolder(dir / "pictures", true, "--out", {"pose_*.png"}));
  CHECK(fs::exists(dir / "pictures" / "pose_0001.png"));
  // "pose_*.png" matches neither "pose_.jpg" nor "xpose_1.png": such a folder is not deleted.
  fs::create_directories(dir / "other");
  dinemo::test::WriteText(dir / "other" / "pose_.jpg", "x");
  dinemo::test::WriteText(dir / "other" / "xpose_1.png", "x");
  CHECK_THROWS_WITH(dinemo::io::PrepareOutputFolder(dir / "other", true, "--out", {"pose_*.png"}),
                    Catch::Contains("holds none of the files"));
  CHECK(fs::exists(dir / "other" / "pose_.jpg"));
  CHECK_NOTHROW(dinemo::io::PrepareOutputFolder(dir / "pictures", true, "--out", {"pose_*.png"}));
  CHECK(fs::is_empty(dir / "pictures"));
}

TEST_CASE("a staged output folder replaces the old one whole, and a killed run's staging is removed", "[io][atomic]") {
  namespace fs = std::filesystem;
  const auto dir = dinemo::test::ScratchDir("staged_folder");
  fs::create_directories(dir / "out");
  dinemo::test::WriteText(dir / "out" / "old.txt", "old");
  const fs::path staging = dinemo::io::StageOutputFolder(dir / "out/");
  CHECK(staging.parent_path() == dir);
  CHECK(fs::is_empty(staging));
  CHECK(fs::exists(dir / "out" / "old.txt"));  // untouched until the commit
  dinemo::test::WriteText(staging / "new.txt", "new");
  dinemo::io::CommitOutputFolder(staging, dir / "out");
  CHECK(fs::exists(dir / "out" / "new.txt"));
  CHECK_FALSE(fs::exists(dir / "out" / "old.txt"));
  CHECK_FALSE(fs::exists(staging));
  // Only "out" and nothing set aside remain.
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  CHECK(entries == 1);
  // A staging folder of a process that no longer runs (PID 2^31 - 1) goes with the next stage.
  fs::create_directories(dir / ".out.tmp-2147483647-0" / "part");
  const fs::path next = dinemo::io::StageOutputFolder(dir / "out");
  CHECK_FALSE(fs::exists(dir / ".out.tmp-2147483647-0"));
  fs::remove_all(next);
}

TEST_CASE("ForEachLine gives every line, and refuses a long one before reading it all", "[io][atomic]") {
  const auto dir = dinemo::test::ScratchDir("for_each_line");
  // Lines that cross the reader's 64 KiB blocks, CRLF endings, a blank line, no final newline.
  const std::string a(70000, 'a'), b(65535, 'b');
  dinemo::test::WriteText(dir / "t.txt", a + "\r\n" + b + "\n\nlast");
  std::vector<std::pair<std::string, std::size_t>> got;
  dinemo::io::ForEachLine(dir / "t.txt", 70001, [&](std::string_view text, std::size_t n) { got.emplace_back(text, n); });
  REQUIRE(got.size() == 4);
  CHECK(got[0] == std::pair<std::string, std::size_t>{a, 1});
  CHECK(got[1] == std::pair<std::string, std::size_t>{b, 2});
  CHECK(got[2] == std::pair<std::string, std::size_t>{"", 3});
  CHECK(got[3] == std::pair<std::string, std::size_t>{"last", 4});
  // The CR counts towards the limit while the line is read: 70000 is one byte short.
  got.clear();
  CHECK_THROWS_WITH(dinemo::io::ForEachLine(dir / "t.txt", 70000,
                                            [&](std::string_view text, std::size_t n) { got.emplace_back(text, n); }),
                    Catch::Contains("t.txt line 1: longer than the limit of 70000 bytes"));
  CHECK(got.empty());
  dinemo::test::WriteText(dir / "empty.txt", "");
  std::size_t calls = 0;
  dinemo::io::ForEachLine(dir / "empty.txt", 8, [&](std::string_view, std::size_t) { ++calls; });
  CHECK(calls == 0);
}

TEST_CASE("RemoveStaleTemporaries removes a killed writer's temporaries only", "[io][atomic]") {
  namespace fs = std::filesystem;
  const auto dir = dinemo::test::ScratchDir("atomic_stale");
  const auto touch = [&](const std::string& name) { std::ofstream(dir / name) << "x"; };
  // PID 2^31 - 1 is above any pid_max, so no process has it.
  const std::string dead = ".checkpoint.json.tmp-2147483647-3";
  const std::string alive = ".checkpoint.json.tmp-" + std::to_string(::getpid()) + "-0";
  const std::vector<std::string> kept = {alive, "checkpoint.json", ".checkpoint.json.tmp-x-1",
                                         ".checkpoint.json.tmp-2147483647", ".other.tmp-2147483647-0"};
  touch(dead);
  for (const auto& k : kept) touch(k);
  CHECK(dinemo::io::RemoveStaleTemporaries(dir, {"checkpoint.json", "loss.csv"}) == 1);
  CHECK_FALSE(fs::exists(dir / dead));
  for (const auto& k : kept) CHECK(fs::exists(dir / k));
  CHECK(dinemo::io::RemoveStaleTemporaries(dir / "absent", {"checkpoint.json"}) == 0);
}
