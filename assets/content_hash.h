// Content hashes (SHA-256, lower-case hex) of bytes and of sets of files.
//
// HashFiles hashes, in the given order, each file's path relative to `root`
// and its bytes, so renaming or editing any file changes the hash. Errors:
// NotFound / Internal naming the file. Thread-safe.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace e2eaff::assets {

std::string Sha256Hex(absl::string_view bytes);

// `relative_paths` are relative to `root`; they are sorted and de-duplicated
// before hashing so the result does not depend on the order given.
absl::StatusOr<std::string> HashFiles(const std::string& root,
                                      std::vector<std::string> relative_paths);

// 64-bit FNV-1a, for checksums of cache payloads.
uint64_t Fnv1a64(const void* data, size_t size, uint64_t seed = 1469598103934665603ULL);

absl::StatusOr<std::string> ReadFileToString(const std::string& path);
absl::Status WriteStringToFile(const std::string& path, absl::string_view bytes);

}  // namespace e2eaff::assets
