// .npz archives via libzip, each member parsed from memory by ParseNpy.
#include <zip.h>

#include <memory>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/io/limits.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

std::map<std::string, NpyArray> ReadNpz(const fs::path& path) {
  const std::string source = path.string();
  // Read into memory first: the archive is parsed from a buffer, never reopened by name.
  const auto bytes = ReadFileBytes(path);
  DINEMO_CHECK(!bytes.empty(), source, ": empty file, not a .npz archive");
  zip_error_t zerr;
  zip_error_init(&zerr);
  zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &zerr);
  DINEMO_CHECK(src != nullptr, source, ": ", zip_error_strerror(&zerr));
  zip_t* raw = zip_open_from_source(src, ZIP_RDONLY | ZIP_CHECKCONS, &zerr);
  if (raw == nullptr) {
    zip_source_free(src);
    const std::string msg = zip_error_strerror(&zerr);
    zip_error_fini(&zerr);
    Fail(source, ": not a valid .npz (zip) archive: ", msg);
  }
  zip_error_fini(&zerr);
  const std::unique_ptr<zip_t, void (*)(zip_t*)> archive(raw, [](zip_t* z) { zip_discard(z); });

  std::map<std::string, NpyArray> out;
  const zip_int64_t n = zip_get_num_entries(archive.get(), 0);
  DINEMO_CHECK(n >= 0, source, ": cannot list the archive");
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    zip_stat_init(&st);
    DINEMO_CHECK(zip_stat_index(archive.get(), static_cast<zip_uint64_t>(i), 0, &st) == 0 &&
                     (st.valid & ZIP_STAT_NAME) && (st.valid & ZIP_STAT_SIZE),
                 source, ": cannot read entry ", i, ": ", zip_strerror(archive.get()));
    std::string name = st.name;
    if (!name.empty() && name.back() == '/') continue;  // folder entry
    const std::uint64_t max_bytes = CurrentInputLimits().npz_member_bytes;
    DINEMO_CHECK(st.size <= max_bytes, source, ": member '", name, "' is too large (", st.size,
                 " bytes; the limit npz_member_bytes is ", max_bytes, ")");
    const std::unique_ptr<zip_file_t, int (*)(zip_file_t*)> file(
        zip_fopen_index(archive.get(), static_cast<zip_uint64_t>(i), 0), zip_fclose);
    DINEMO_CHECK(file != nullptr, source, ": cannot open member '", name, "': ",
                 zip_strerror(archive.get()));
    std::vector<std::byte> data(static_cast<std::size_t>(st.size));
    zip_uint64_t got = 0;
    while (got < st.size) {
      const zip_int64_t r = zip_fread(file.get(), data.data() + got, st.size - got);
      DINEMO_CHECK(r > 0, source, ": member '", name, "' is truncated or corrupt (",
                   r < 0 ? zip_file_strerror(file.get()) : "unexpected end", ")");
      got += static_cast<zip_uint64_t>(r);
    }
    const std::string member = source + "[" + name + "]";
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
    out[name] = ParseNpy(data, member);
  }
  return out;
}

}  // namespace dinemo::io
