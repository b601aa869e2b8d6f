#include "dinemo/io/atomic_file.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <system_error>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace {

// Unique within the process (counter) and across processes (pid): concurrent writers of the
// same target never share a temporary.
// ".NAME.tmp-": the start of every temporary of the file NAME, then "PID-N". Appended one by one:
// GCC 12 -Wrestrict misfires on chained operator+ here.
std::string TempPrefix(std::string_view filename) {
  std::string prefix(".");
  prefix.append(filename);
  prefix.append(".tmp-");
  return prefix;
}

fs::path TempPathFor(const fs::path& path) {
  static std::atomic<unsigned long> counter{0};
  std::string name = TempPrefix(path.filename().string());
  name.append(std::to_string(::getpid()));
  name.push_back('-');
  name.append(std::to_string(counter.fetch_add(1)));
  return path.parent_path() / name;
}

void RemoveQuietly(const fs::path& p) {
  std::error_code ec;
  fs::remove(p, ec);
}

// Flushes the file contents to disk before the rename makes them visible under the final name.
void SyncFile(const fs::path& p) {
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  (void)::fsync(fd);
  (void)::close(fd);
}

void RenameInto(const fs::path& tmp, const fs::path& path) {
  std::error_code ec;
  fs::rename(tmp, path, ec);
  DINEMO_CHECK(!ec, path.string(), ": cannot rename the temporary file into place: ",
               ec.message());
}

/// The (device, inode) of every file marked by ProtectInput.
struct InputRegistry {
  std::mutex mutex;
  std::set<std::pair<dev_t, ino_t>> files;
};
InputRegistry& Inputs() {
  static InputRegistry registry;
  return registry;
}

std::optional<std::pair<dev_t, ino_t>> FileIdentity(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  return std::pair<dev_t, ino_t>(st.st_dev, st.st_ino);
}

void CheckNotInput(const fs::path& path, std::string_view what) {
  DINEMO_CHECK(!IsProtectedInput(path), what, what.empty() ? "" : ": ", path.string(),
               " is an input of this run; refusing to replace it (write the output elsewhere)");
}

}  // namespace

void ProtectInput(const fs::path& path) {
  const auto id = FileIdentity(path);
  if (!id) return;
  InputRegistry& r = Inputs();
  const std::lock_guard<std::mutex> lock(r.mutex);
  r.files.insert(*id);
}

bool IsProtectedInput(const fs::path& path) {
  const auto id = FileIdentity(path);
  if (!id) return false;
  InputRegistry& r = Inputs();
  const std::lock_guard<std::mutex> lock(r.mutex);
  return r.files.count(*id) > 0;
}

void WriteFileAtomic(const fs::path& path, std::string_view bytes) {
  WriteFileAtomic(path, [&](const fs::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    DINEMO_CHECK(f != nullptr, path.string(), ": cannot create a file in ",
                 path.parent_path().string(), ": ", std::strerror(errno));
    const std::size_t n = bytes.empty() ? 0 : std::fwrite(bytes.data(), 1, bytes.size(), f);
    const bool ok = n == bytes.size() && std::fflush(f) == 0 && ::fsync(::fileno(f)) == 0;
    const int err = errno;
    const bool closed = std::fclose(f) == 0;
    DINEMO_CHECK(ok && closed, path.string(), ": write failed: ", std::strerror(err));
  });
}

void WriteFileAtomic(const fs::path& path,
                     const std::function<void(const fs::path& tmp)>& writer) {
  DINEMO_CHECK(!path.empty() && path.has_filename(), "WriteFileAtomic: empty output path");
  const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  DINEMO_CHECK(fs::is_directory(dir), path.string(), ": the folder ", dir.string(),
               " does not exist");
  DINEMO_CHECK(!fs::is_directory(path), path.string(), ": is a folder");
  // A rename replaces whatever the name points at: a symlink (not its target), a device node or a
  // FIFO would be swapped for a regular file. Only a regular file (or nothing) may be replaced.
  std::error_code ec;
  const auto status = fs::symlink_status(path, ec);
  DINEMO_CHECK(!fs::exists(status) || fs::is_regular_file(status), path.string(), ": exists and is not a regular ",
               "file (", fs::is_symlink(status) ? "a symbolic link" : "a device, FIFO or socket",
               "); refusing to replace it");
  CheckNotInput(path, "");
  const fs::path tmp = TempPathFor(dir / path.filename());
  try {
    writer(tmp);
    DINEMO_CHECK(fs::is_regular_file(tmp), path.string(), ": the writer produced no file");
    SyncFile(tmp);
    RenameInto(tmp, path);
  } catch (const Error&) {
    RemoveQuietly(tmp);
    throw;
  } catch (const std::exception& e) {
    RemoveQuietly(tmp);
    Fail(path.string(), ": write failed: ", e.what());
  }
}

namespace {

// "what: " before a message, or nothing when `what` is empty.
std::string Prefix(std::string_view what) { return what.empty() ? std::string() : std::string(what) + ": "; }

// The nearest existing ancestor of `path` (itself excluded) must be a writable folder, so that
// the missing folders on the way can be created and the file written.
void CheckWritableAncestor(const fs::path& path, std::string_view what) {
  std::error_code ec;
  fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  while (!dir.empty() && !fs::exists(fs::symlink_status(dir, ec)) && dir.has_relative_path()) dir = dir.parent_path();
  if (dir.empty()) dir = ".";
  DINEMO_CHECK(fs::is_directory(dir, ec), Prefix(what), dir.string(), " is a file, not a folder, so ", path.string(),
               " cannot be written");
  DINEMO_CHECK(::access(dir.c_str(), W_OK) == 0, Prefix(what), "the folder ", dir.string(), " is not writable");
  // access() says yes to root everywhere, /proc included: a file is created there and removed.
  const fs::path probe = dir / (".dinemo-probe-" + std::to_string(::getpid()));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  const int err = errno;
  if (fd >= 0) {
    ::close(fd);
    ::unlink(probe.c_str());
  }
  DINEMO_CHECK(fd >= 0 || err == EEXIST, Prefix(what), "cannot create a file in ", dir.string(), ": ",
               std::strerror(err));
}

}  // namespace

void CheckOutputFile(const fs::path& path, std::string_view what) {
  DINEMO_CHECK(!path.empty() && path.has_filename(), Prefix(what), "empty output path");
  std::error_code ec;
  const auto status = fs::symlink_status(path, ec);
  DINEMO_CHECK(!fs::is_directory(status), Prefix(what), path.string(), " is a folder, not a file");
  DINEMO_CHECK(!fs::exists(status) || fs::is_regular_file(status), Prefix(what), path.string(),
               " exists and is not a regular file; refusing to replace it");
  CheckNotInput(path, what);
  CheckWritableAncestor(path, what);
}

void CheckOutputFolder(const fs::path& folder, bool replace, std::string_view what,
                       std::initializer_list<std::string_view> markers) {
  DINEMO_CHECK(!folder.empty(), Prefix(what), "empty output folder");
  std::error_code ec;
  const auto status = fs::symlink_status(folder, ec);
  if (!fs::exists(status)) {
    CheckWritableAncestor(folder, what);
    return;
  }
  DINEMO_CHECK(fs::is_directory(fs::status(folder, ec)), Prefix(what), folder.string(), " is a file, not a folder");
  if (fs::is_empty(folder, ec)) return;
  DINEMO_CHECK(replace, Prefix(what), folder.string(),
               " is not empty: give a new or empty folder, or --force to replace what it holds");
  // A marker is a file name, or a pattern with one '*' (any characters) such as "pose_*.png".
  const auto matches = [](std::string_view marker, std::string_view name) {
    const auto star = marker.find('*');
    if (star == std::string_view::npos) return marker == name;
    const auto head = marker.substr(0, star), tail = marker.substr(star + 1);
    return name.size() >= head.size() + tail.size() && name.starts_with(head) && name.ends_with(tail);
  };
  bool ours = false;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    ours = std::any_of(markers.begin(), markers.end(), [&](std::string_view m) { return matches(m, name); });
    if (ours) break;
  }
  DINEMO_CHECK(ours, Prefix(what), folder.string(), " holds none of the files this command writes; --force does not ",
               "delete it");
  DINEMO_CHECK(::access(folder.c_str(), W_OK) == 0, Prefix(what), "the folder ", folder.string(), " is not writable");
}

void PrepareOutputFolder(const fs::path& folder, bool replace, std::string_view what,
                         std::initializer_list<std::string_view> markers) {
  CheckOutputFolder(folder, replace, what, markers);
  std::error_code ec;
  if (fs::exists(folder, ec) && !fs::is_empty(folder, ec)) fs::remove_all(folder);
  fs::create_directories(folder, ec);
  DINEMO_CHECK(!ec, Prefix(what), "cannot create the folder ", folder.string(), ": ", ec.message());
}

namespace {
// `folder` without a trailing separator or dot components, so that it has a file name.
fs::path Named(const fs::path& folder) {
  fs::path p = folder.lexically_normal();
  if (!p.has_filename()) p = p.parent_path();
  return p;
}
}  // namespace

fs::path StageOutputFolder(const fs::path& folder) {
  const fs::path target = Named(folder);
  DINEMO_CHECK(!target.empty() && target.filename() != "..", folder.string(), ": not a folder name to write");
  const fs::path parent = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  std::error_code ec;
  fs::create_directories(parent, ec);
  DINEMO_CHECK(!ec, "cannot create the folder ", parent.string(), ": ", ec.message());
  RemoveStaleTemporaries(parent, {target.filename().string()});
  const fs::path staging = TempPathFor(parent / target.filename());
  fs::create_directory(staging, ec);
  DINEMO_CHECK(!ec, "cannot create the staging folder ", staging.string(), ": ", ec.message());
  return staging;
}

void CommitOutputFolder(const fs::path& staging, const fs::path& folder) {
  const fs::path target = Named(folder);
  std::error_code ec;
  fs::path aside;
  if (fs::exists(fs::symlink_status(target, ec))) {
    aside = TempPathFor(target);
    fs::rename(target, aside, ec);
    DINEMO_CHECK(!ec, folder.string(), ": cannot move the previous output aside: ", ec.message());
  }
  fs::rename(staging, target, ec);
  if (ec) {
    std::error_code back;
    if (!aside.empty()) fs::rename(aside, target, back);
    Fail(folder.string(), ": cannot put the new output in place: ", ec.message());
  }
  if (!aside.empty()) fs::remove_all(aside, ec);
}

void WriteFolderAtomic(const fs::path& folder, const std::function<void(const fs::path& staging)>& writer) {
  const fs::path staging = StageOutputFolder(folder);
  try {
    writer(staging);
    CommitOutputFolder(staging, folder);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staging, ec);
    throw;
  }
}

std::size_t RemoveStaleTemporaries(const fs::path& folder, std::initializer_list<std::string_view> names) {
  std::size_t removed = 0;
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return 0;
  std::vector<std::string> prefixes;
  for (const std::string_view name : names) prefixes.push_back(TempPrefix(name));
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    const std::string file = entry.path().filename().string();
    for (const std::string& prefix : prefixes) {
      if (!file.starts_with(prefix)) continue;
      // PID-N, both decimal: anything else is not a temporary of WriteFileAtomic.
      const std::string rest = file.substr(prefix.size());
      const auto dash = rest.find('-');
      const auto digits = [](std::string_view t) {
        return !t.empty() && t.size() <= 18 && std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; });
      };
      if (dash == std::string::npos || !digits(std::string_view(rest).substr(0, dash)) ||
          !digits(std::string_view(rest).substr(dash + 1)))
        continue;
      const long long pid = std::stoll(rest.substr(0, dash));
      const bool running = pid > 0 && pid <= INT_MAX && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM);
      // A killed command's staging folder (StageOutputFolder) goes the same way.
      if (running) continue;
      if (entry.is_regular_file(ec) && fs::remove(entry.path(), ec)) ++removed;
      else if (entry.is_directory(ec) && !entry.is_symlink(ec) && fs::remove_all(entry.path(), ec) > 0) ++removed;
    }
  }
  return removed;
}

void CheckInputFile(const fs::path& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_regular_file(st)) return;
  DINEMO_CHECK(fs::exists(st), path.string(), ": no such file");
  DINEMO_CHECK(!fs::is_directory(st), path.string(), ": is a folder, not a file");
  Fail(path.string(), ": is not a regular file (a FIFO, a device or a socket); give a file");
}

namespace {
// The whole file `path` (at most `max_bytes`) in a Container of 1-byte elements, read once.
template <typename Container>
Container ReadWhole(const fs::path& path, std::size_t max_bytes) {
  std::error_code ec;
  CheckInputFile(path);
  const auto size = fs::file_size(path, ec);
  DINEMO_CHECK(!ec, path.string(), ": cannot read the file size: ", ec.message());
  DINEMO_CHECK(size <= max_bytes, path.string(), ": file has ", size, " bytes, more than the limit ",
               max_bytes);
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good(), path.string(), ": cannot open for reading");
  Container data(static_cast<std::size_t>(size), typename Container::value_type{});
  if (!data.empty()) in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(size));
  DINEMO_CHECK(static_cast<std::uintmax_t>(in.gcount()) == size || data.empty(), path.string(),
               ": short read (", in.gcount(), " of ", size, " bytes)");
  return data;
}
}  // namespace

std::vector<std::byte> ReadFileBytes(const fs::path& path, std::size_t max_bytes) {
  return ReadWhole<std::vector<std::byte>>(path, max_bytes);
}

std::string ReadFileText(const fs::path& path, std::size_t max_bytes) { return ReadWhole<std::string>(path, max_bytes); }

void ForEachLine(const fs::path& path, std::size_t max_line_bytes,
                 const std::function<void(std::string_view text, std::size_t number)>& line,
                 std::string_view limit_name) {
  CheckInputFile(path);
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good(), path.string(), ": cannot open for reading");
  std::string block(std::size_t{1} << 16, '\0');
  std::string current;  // the line being read, at most max_line_bytes long
  std::size_t number = 1;
  const auto emit = [&] {
    if (!current.empty() && current.back() == '\r') current.pop_back();
    line(current, number);
    current.clear();
    ++number;
  };
  while (in) {
    in.read(block.data(), static_cast<std::streamsize>(block.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    std::size_t begin = 0;
    while (begin < got) {
      const auto newline = static_cast<const char*>(std::memchr(block.data() + begin, '\n', got - begin));
      const std::size_t end = newline ? static_cast<std::size_t>(newline - block.data()) : got;
      DINEMO_CHECK(current.size() + (end - begin) <= max_line_bytes, path.string(), " line ", number,
                   ": longer than the limit ", limit_name, limit_name.empty() ? "of " : " = ", max_line_bytes,
                   " bytes");
      current.append(block, begin, end - begin);
      if (!newline) break;
      emit();
      begin = end + 1;
    }
  }
  DINEMO_CHECK(in.eof() && !in.bad(), path.string(), ": read error after line ", number - 1);
  if (!current.empty()) emit();
}

}  // namespace dinemo::io
