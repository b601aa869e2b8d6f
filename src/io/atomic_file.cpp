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

void CheckOutputFile(const fs::path& path, std::string_view what) {
  DINEMO_CHECK(!path.empty() && path.has_filename(), what, ": empty output path");
  std::error_code ec;
  const auto status = fs::symlink_status(path, ec);
  DINEMO_CHECK(!fs::is_directory(status), what, ": ", path.string(), " is a folder, not a file");
  DINEMO_CHECK(!fs::exists(status) || fs::is_regular_file(status), what, ": ", path.string(),
               " exists and is not a regular file; refusing to replace it");
  CheckNotInput(path, what);
  // The nearest existing ancestor must be a writable folder.
  fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  while (!dir.empty() && !fs::exists(dir, ec)) dir = dir.parent_path();
  if (dir.empty()) dir = ".";
  DINEMO_CHECK(fs::is_directory(dir, ec), what, ": ", dir.string(), " is not a folder, so ", path.string(),
               " cannot be written");
  DINEMO_CHECK(::access(dir.c_str(), W_OK) == 0, what, ": the folder ", dir.string(), " is not writable");
}

void PrepareOutputFolder(const fs::path& folder, bool replace, std::string_view what,
                         std::initializer_list<std::string_view> markers) {
  std::error_code ec;
  if (!fs::exists(folder, ec)) {
    fs::create_directories(folder);
    return;
  }
  DINEMO_CHECK(fs::is_directory(folder, ec), what, ": ", folder.string(), " is not a folder");
  if (fs::is_empty(folder, ec)) return;
  DINEMO_CHECK(replace, what, ": ", folder.string(),
               " is not empty: give a new or empty folder, or --force to replace what it holds");
  const bool ours = std::any_of(markers.begin(), markers.end(),
                                [&](std::string_view m) { return fs::exists(folder / std::string(m), ec); });
  DINEMO_CHECK(ours, what, ": ", folder.string(), " holds none of the files this command writes; --force does not ",
               "delete it");
  fs::remove_all(folder);
  fs::create_directories(folder);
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
      if (!running && entry.is_regular_file(ec) && fs::remove(entry.path(), ec)) ++removed;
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

std::vector<std::byte> ReadFileBytes(const fs::path& path, std::size_t max_bytes) {
  std::error_code ec;
  CheckInputFile(path);
  const auto size = fs::file_size(path, ec);
  DINEMO_CHECK(!ec, path.string(), ": cannot read the file size: ", ec.message());
  DINEMO_CHECK(size <= max_bytes, path.string(), ": file has ", size, " bytes, more than the limit ",
               max_bytes);
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good(), path.string(), ": cannot open for reading");
  std::vector<std::byte> bytes(static_cast<std::size_t>(size));
  if (!bytes.empty()) in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  DINEMO_CHECK(static_cast<std::uintmax_t>(in.gcount()) == size || bytes.empty(), path.string(),
               ": short read (", in.gcount(), " of ", size, " bytes)");
  return bytes;
}

std::string ReadFileText(const fs::path& path, std::size_t max_bytes) {
  const auto bytes = ReadFileBytes(path, max_bytes);
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}

}  // namespace dinemo::io
