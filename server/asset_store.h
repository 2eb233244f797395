// Serves object assets to workers by content hash (Learner.FetchAsset).
//
// Contract: Add() registers a directory under its hash; Stream() sends every
// regular file below it, sorted by path, in chunks of at most `chunk_bytes`,
// the last chunk flagged. Unknown hashes are NOT_FOUND. Thread-safe after the
// registrations (read-only map).
#pragma once

#include <functional>
#include <map>
#include <string>

#include "absl/status/status.h"
#include "e2eaff/v1/learner.pb.h"

namespace e2eaff::server {

class AssetStore {
 public:
  void Add(const std::string& hash, const std::string& dir);
  bool Has(const std::string& hash) const { return dirs_.count(hash) > 0; }
  // Calls `write` per chunk; stops early (CANCELLED) when it returns false.
  absl::Status Stream(const std::string& hash,
                      const std::function<bool(const v1::AssetChunk&)>& write,
                      int chunk_bytes = 1 << 20) const;

 private:
  std::map<std::string, std::string> dirs_;
};

}  // namespace e2eaff::server
