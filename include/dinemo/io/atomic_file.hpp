#pragma once
/// \file
/// Atomic file output (write a temporary file next to the target, then rename it over the target)
/// and whole-file input. Every writer in dinemo::io goes through WriteFileAtomic, so a crash or a
/// failed write never leaves a half-written file under the final name.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo::io {

/// Writes `bytes` to `path` atomically: a temporary file in the same folder is written, flushed
/// to disk and renamed onto `path`. On failure the temporary is removed and dinemo::Error names
/// `path`. The folder must exist. An existing `path` must be a regular file: a symbolic link, a
/// device node, a FIFO or a socket is refused, not replaced, and so is an input of this process
/// (ProtectInput).
void WriteFileAtomic(const std::filesystem::path& path, std::string_view bytes);

/// Same, for writers that need a file name (third-party libraries): `writer(tmp)` must create
/// the file `tmp` (same folder as `path`); it is then renamed onto `path`. If the writer throws
/// or leaves no file, the temporary is removed and the error propagates (as dinemo::Error).
void WriteFileAtomic(const std::filesystem::path& path,
                     const std::function<void(const std::filesystem::path& tmp)>& writer);

/// Marks the file `path` as an input of this process: WriteFileAtomic and CheckOutputFile refuse
/// to replace it, whatever name reaches it (files are compared by device and inode, so another
/// spelling, a hard link or a symbolic link to it are refused too). The CLI marks every input
/// file option and every file of an input dataset (ProtectDatasetInputs) before the work starts.
/// A path that is not an existing file is ignored. Thread-safe.
void ProtectInput(const std::filesystem::path& path);

/// True when `path` names an existing file marked by ProtectInput.
[[nodiscard]] bool IsProtectedInput(const std::filesystem::path& path);

/// Checks, before any work, that WriteFileAtomic(path) can succeed as far as the file system
/// tells now: `path` is not a folder, a non-regular file or an input of this process, and its
/// nearest existing ancestor is a writable folder (callers create the missing ones). An
/// existing regular file passes: it is replaced. dinemo::Error starting with `what` (a flag).
void CheckOutputFile(const std::filesystem::path& path, std::string_view what);

/// Checks, before any work, that PrepareOutputFolder(folder, replace, what, markers) will
/// succeed, changing nothing: `folder` is absent (with a writable ancestor), empty, or, with
/// `replace`, holds one of `markers`.
void CheckOutputFolder(const std::filesystem::path& folder, bool replace, std::string_view what,
                       std::initializer_list<std::string_view> markers);

/// Makes `folder` the empty output folder of one command run (created if absent). A non-empty
/// folder is refused unless `replace`; with `replace` it is deleted first, but only if it holds
/// one of `markers` (files such a run writes, e.g. annotations.jsonl, or a pattern with one '*'
/// such as "pose_*.png"), so that a mistyped path is never deleted. Errors start with `what` (the flag) and name the folder.
void PrepareOutputFolder(const std::filesystem::path& folder, bool replace, std::string_view what,
                         std::initializer_list<std::string_view> markers);

/// A new empty folder beside `folder` (".NAME.tmp-PID-N" in its parent, which is created if
/// absent) where a command writes its whole output folder; CommitOutputFolder then puts it in
/// place. Staging folders of killed processes for the same name are removed first.
[[nodiscard]] std::filesystem::path StageOutputFolder(const std::filesystem::path& folder);

/// Puts `staging` (StageOutputFolder) in the place of `folder`. An existing `folder` is renamed
/// aside first and deleted once the new one is in place, so an interruption at any moment leaves
/// the old output or the new one, never a mix or nothing. Callers check `folder` first
/// (CheckOutputFolder).
void CommitOutputFolder(const std::filesystem::path& staging, const std::filesystem::path& folder);

/// WriteFileAtomic for a whole folder: `writer(staging)` fills a StageOutputFolder, which
/// CommitOutputFolder then puts in the place of `folder`. If the writer throws, the staging folder
/// is removed and `folder` is as it was; the error propagates.
void WriteFolderAtomic(const std::filesystem::path& folder,
                       const std::function<void(const std::filesystem::path& staging)>& writer);

/// Removes the temporaries that WriteFileAtomic left in `folder` for the targets `names` when the
/// writing process was killed (".NAME.tmp-PID-N" whose PID no longer runs); those of a running
/// process and every other file are kept; a folder of that name (a StageOutputFolder) is removed
/// too. Returns how many were removed.
std::size_t RemoveStaleTemporaries(const std::filesystem::path& folder,
                                   std::initializer_list<std::string_view> names);

/// Refuses `path` as an input file unless it is a regular file (a symlink to one counts): the
/// error says whether it is missing, a folder, or a FIFO, device or socket.
void CheckInputFile(const std::filesystem::path& path);

/// Reads a whole file into memory; dinemo::Error naming `path` when it cannot be opened or read.
/// Refuses files larger than `max_bytes` (a guard against reading a device or a huge file by
/// mistake).
[[nodiscard]] std::vector<std::byte> ReadFileBytes(const std::filesystem::path& path,
                                                   std::size_t max_bytes = std::size_t(1) << 32);

/// ReadFileBytes as a std::string (text formats), read into the string without a second copy.
[[nodiscard]] std::string ReadFileText(const std::filesystem::path& path,
                                       std::size_t max_bytes = std::size_t(1) << 32);

/// Calls `line(text, number)` for each line of the text file `path` (numbered from 1; the line
/// feed and a trailing carriage return removed; a last line without a line feed included),
/// reading the file in blocks: memory stays O(max_line_bytes) whatever the file's size. A line
/// longer than `max_line_bytes` is refused as soon as that many bytes have been read, with
/// dinemo::Error naming `path`, the line and `limit_name` (the limit's name, when not empty).
/// Errors thrown by `line` propagate.
void ForEachLine(const std::filesystem::path& path, std::size_t max_line_bytes,
                 const std::function<void(std::string_view text, std::size_t number)>& line,
                 std::string_view limit_name = {});

}  // namespace dinemo::io
