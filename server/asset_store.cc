#include "server/asset_store.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "rpc/echo.h"

namespace e2eaff::server {

namespace fs = std::filesystem;

void AssetStore::Add(const std::string& hash, const std::string& dir) { dirs_[hash] = dir; }

absl::Status AssetStore::Stream(const std::string& hash,
                                const std::function<bool(const v1::AssetChunk&)>& write,
                                int chunk_bytes) const {
  auto it = dirs_.find(hash);
  if (it == dirs_.end()) {
    return absl::NotFoundError(absl::StrCat("asset_hash '", rpc::EchoForError(hash), "' is not in the catalogue"));
  }
  const fs::path root(it->second);
  std::vector<fs::path> files;
  std::error_code ec;
  for (auto entry = fs::recursive_directory_iterator(root, ec);
       !ec && entry != fs::recursive_directory_iterator(); entry.increment(ec)) {
    if (entry->is_regular_file()) files.push_back(entry->path());
  }
  if (ec) return absl::InternalError(absl::StrCat("cannot list asset '", root.string(), "': ", ec.message()));
  std::sort(files.begin(), files.end());
  std::vector<char> buf(chunk_bytes);
  for (size_t f = 0; f < files.size(); ++f) {
    std::ifstream in(files[f], std::ios::binary);
    if (!in) return absl::InternalError(absl::StrCat("cannot read '", files[f].string(), "'"));
    const int64_t size = static_cast<int64_t>(fs::file_size(files[f]));
    const std::string rel = fs::relative(files[f], root).generic_string();
    int64_t offset = 0;
    do {
      in.read(buf.data(), chunk_bytes);
      const std::streamsize got = in.gcount();
      v1::AssetChunk chunk;
      chunk.set_path(rel);
      chunk.set_offset(offset);
      chunk.set_file_size(size);
      chunk.set_data(buf.data(), static_cast<size_t>(got));
      offset += got;
      chunk.set_last(f + 1 == files.size() && offset >= size);
      if (!write(chunk)) return absl::CancelledError("client went away");
    } while (offset < size);
  }
  if (files.empty()) return absl::InternalError(absl::StrCat("asset '", root.string(), "' has no files"));
  return absl::OkStatus();
}

}  // namespace e2eaff::server
