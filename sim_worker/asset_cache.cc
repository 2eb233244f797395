#include "sim_worker/asset_cache.h"

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "rpc/credentials.h"

namespace e2eaff::sim {

namespace fs = std::filesystem;

namespace {
bool SafeRelativePath(const std::string& p) {
  if (p.empty() || p.size() > 512 || p[0] == '/') return false;
  for (absl::string_view part : absl::StrSplit(p, '/')) {
    if (part.empty() || part == "." || part == "..") return false;
  }
  return true;
}
bool SafeHash(const std::string& h) {
  if (h.empty() || h.size() > 128) return false;
  for (char c : h) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')) return false;
  }
  return true;
}
}  // namespace

absl::StatusOr<std::string> AssetCache::Get(v1::Learner::StubInterface& stub,
                                            const std::string& token,
                                            const std::string& worker_id,
                                            const std::string& hash) {
  if (!SafeHash(hash)) return absl::InvalidArgumentError(absl::StrCat("asset hash '", hash, "' is malformed"));
  const fs::path final_dir = fs::path(root_) / hash;
  if (fs::exists(final_dir / ".complete")) return final_dir.string();
  std::error_code ec;
  fs::create_directories(root_, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create cache '", root_, "': ", ec.message()));
  const fs::path tmp = fs::path(root_) / absl::StrCat(".", hash, ".partial-", getpid());
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);

  grpc::ClientContext ctx;
  rpc::AttachToken(ctx, token);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::FetchAssetRequest req;
  req.set_asset_hash(hash);
  req.set_worker_id(worker_id);
  auto reader = stub.FetchAsset(&ctx, req);
  v1::AssetChunk chunk;
  bool saw_last = false;
  std::string open_path;
  std::ofstream out;
  int64_t expected = 0, written = 0;
  auto finish_file = [&]() -> absl::Status {
    if (open_path.empty()) return absl::OkStatus();
    out.close();
    if (written != expected) {
      return absl::DataLossError(absl::StrCat("asset file '", open_path, "' has ", written,
                                              " bytes, expected ", expected));
    }
    open_path.clear();
    return absl::OkStatus();
  };
  while (reader->Read(&chunk)) {
    if (!SafeRelativePath(chunk.path())) {
      fs::remove_all(tmp, ec);
      return absl::InvalidArgumentError(absl::StrCat("server sent unsafe asset path '", chunk.path(), "'"));
    }
    if (chunk.path() != open_path) {
      if (auto st = finish_file(); !st.ok()) return st;
      const fs::path dest = tmp / chunk.path();
      fs::create_directories(dest.parent_path(), ec);
      out.open(dest, std::ios::binary | std::ios::trunc);
      if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write '", dest.string(), "'"));
      open_path = chunk.path();
      expected = chunk.file_size();
      written = 0;
    }
    if (chunk.offset() != written) {
      return absl::DataLossError(absl::StrCat("asset chunk of '", chunk.path(), "' at offset ",
                                              chunk.offset(), ", expected ", written));
    }
    out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
    written += static_cast<int64_t>(chunk.data().size());
    saw_last = saw_last || chunk.last();
  }
  grpc::Status st = reader->Finish();
  if (!st.ok()) {
    fs::remove_all(tmp, ec);
    return absl::Status(static_cast<absl::StatusCode>(st.error_code()),
                        absl::StrCat("FetchAsset(", hash, "): ", st.error_message()));
  }
  if (auto fst = finish_file(); !fst.ok()) return fst;
  if (!saw_last) {
    fs::remove_all(tmp, ec);
    return absl::DataLossError(absl::StrCat("asset ", hash, " ended without its last chunk"));
  }
  std::ofstream(tmp / ".complete") << hash << "\n";
  fs::rename(tmp, final_dir, ec);
  if (ec) {  // another worker won the race
    fs::remove_all(tmp, ec);
    if (!fs::exists(final_dir / ".complete")) {
      return absl::InternalError(absl::StrCat("cannot install asset into '", final_dir.string(), "'"));
    }
  }
  return final_dir.string();
}

}  // namespace e2eaff::sim
