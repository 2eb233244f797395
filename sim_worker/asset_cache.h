// The worker's local cache of object assets, filled by Learner.FetchAsset.
//
// Contract: an asset is stored under <root>/<hash>/ and is visible only once
// complete: chunks are written to a private temporary directory that is
// renamed into place after the last chunk. Paths from the wire are checked
// (relative, no "..", no empty components); sizes must match. Safe for several
// worker processes sharing one cache directory (rename is atomic; a loser of
// the race discards its copy).
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "e2eaff/v1/learner.grpc.pb.h"

namespace e2eaff::sim {

class AssetCache {
 public:
  explicit AssetCache(std::string root) : root_(std::move(root)) {}
  // The local directory of `hash`, fetching it first when missing.
  absl::StatusOr<std::string> Get(v1::Learner::StubInterface& stub, const std::string& token,
                                  const std::string& worker_id, const std::string& hash);
  const std::string& root() const { return root_; }

 private:
  std::string root_;
};

}  // namespace e2eaff::sim
