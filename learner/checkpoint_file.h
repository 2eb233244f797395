// Checkpoint container files, torch-free.
//
// Format: "E2EAFFCK" | u32 version (1) | u64 payload bytes | u64 FNV-1a-64 of
// the payload | payload | "E2EAFFND". The payload is a sequence of named
// sections (u32 name length, name, u64 data length, data). Integers are
// little-endian (the only byte order this project builds for).
// WriteCheckpointFile writes `<path>.tmp.<pid>`, flushes and fsyncs it,
// renames it over `path` and fsyncs the directory, so `path` is either the
// old or the complete new file. ReadCheckpointFile detects truncation, a bad
// magic, a length mismatch or a checksum mismatch and says which.
// CheckpointDirectory names files "ckpt-<iteration, 10 digits>.e2ck", keeps
// the newest keep_last after each write, and lists candidates newest first.
// BinaryWriter/Reader: append/parse PODs, strings and vectors; the reader
// reports running past the end as an error (never reads out of bounds).
// Threading: stateless functions; objects are not shared.
#pragma once

#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace e2eaff::learner {

using Sections = std::map<std::string, std::string>;

absl::Status WriteCheckpointFile(const std::string& path, const Sections& sections);
absl::StatusOr<Sections> ReadCheckpointFile(const std::string& path);
uint64_t Fnv1a64(const char* data, size_t n);

std::string CheckpointFileName(int64_t iteration);  // "ckpt-0000000200.e2ck"
// Checkpoint files in dir, newest (highest iteration) first.
std::vector<std::string> ListCheckpoints(const std::string& dir);
// Deletes all but the newest keep_last checkpoint files in dir.
absl::Status PruneCheckpoints(const std::string& dir, int keep_last);

// Run files embedded in a policy-only export (policy_export.h): the run's
// config.json as section "run_config" and its environment specs as
// "env_config" (the run's task) and "env_config_<task>" (the other tasks of
// a multi-task run); each section's name with ".json" appended is the file
// name a training run writes beside checkpoints/. EmbeddedRunFiles returns
// file name -> text, empty when the file embeds none (a training checkpoint).
inline constexpr char kRunConfigSection[] = "run_config";
inline constexpr char kEnvConfigSection[] = "env_config";
std::map<std::string, std::string> EmbeddedRunFiles(const Sections& sections);

// Inside a training checkpoint's "torch" section: the actor-critic's
// weights ("ac"), and with learner.ppo.eval_weight_ema > 0 their running
// average over the updates (this archive), which export-policy --weights
// average writes as the export's "ac".
inline constexpr char kEvalAverageArchive[] = "ac_eval_ema";

class BinaryWriter {
 public:
  template <typename T>
  void Pod(const T& v) {
    static_assert(std::is_trivially_copyable<T>::value, "POD only");
    out_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void Str(const std::string& s) {
    Pod<uint64_t>(s.size());
    out_.append(s);
  }
  template <typename T>
  void Vec(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable<T>::value, "POD only");
    Pod<uint64_t>(v.size());
    if (!v.empty()) out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  const std::string& data() const { return out_; }

 private:
  std::string out_;
};

class BinaryReader {
 public:
  BinaryReader(const std::string& data, std::string what) : d_(data), what_(std::move(what)) {}
  template <typename T>
  absl::Status Pod(T* v) {
    if (d_.size() - pos_ < sizeof(T)) return Short(sizeof(T));
    std::memcpy(v, d_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return absl::OkStatus();
  }
  absl::Status Str(std::string* s) {
    uint64_t n = 0;
    absl::Status st = Pod(&n);
    if (!st.ok()) return st;
    if (d_.size() - pos_ < n) return Short(n);
    s->assign(d_.data() + pos_, n);
    pos_ += n;
    return absl::OkStatus();
  }
  template <typename T>
  absl::Status Vec(std::vector<T>* v) {
    uint64_t n = 0;
    absl::Status st = Pod(&n);
    if (!st.ok()) return st;
    if (n > (d_.size() - pos_) / sizeof(T)) return Short(n * sizeof(T));
    v->resize(n);
    if (n) std::memcpy(v->data(), d_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return absl::OkStatus();
  }
  bool AtEnd() const { return pos_ == d_.size(); }

 private:
  absl::Status Short(uint64_t need) const;
  const std::string& d_;
  std::string what_;
  size_t pos_ = 0;
};

}  // namespace e2eaff::learner
