#include "learner/checkpoint_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace e2eaff::learner {
namespace {

constexpr char kMagic[8] = {'E', '2', 'E', 'A', 'F', 'F', 'C', 'K'};
constexpr char kEnd[8] = {'E', '2', 'E', 'A', 'F', 'F', 'N', 'D'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeader = 8 + 4 + 8 + 8;

absl::Status Errno(const std::string& what, const std::string& path) {
  return absl::InternalError(absl::StrCat(what, " ", path, ": ", std::strerror(errno)));
}

}  // namespace

absl::Status BinaryReader::Short(uint64_t need) const {
  return absl::DataLossError(
      absl::StrCat(what_, ": truncated at byte ", pos_, " (needs ", need, " more, has ", d_.size() - pos_, ")"));
}

uint64_t Fnv1a64(const char* data, size_t n) {
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 1099511628211ull;
  }
  return h;
}

absl::Status WriteCheckpointFile(const std::string& path, const Sections& sections) {
  BinaryWriter payload;
  payload.Pod<uint32_t>(static_cast<uint32_t>(sections.size()));
  for (const auto& [name, data] : sections) {
    payload.Str(name);
    payload.Str(data);
  }
  const std::string& p = payload.data();
  BinaryWriter head;
  head.Pod(kMagic);
  head.Pod(kVersion);
  head.Pod<uint64_t>(p.size());
  head.Pod<uint64_t>(Fnv1a64(p.data(), p.size()));
  const std::string tmp = absl::StrCat(path, ".tmp.", ::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Errno("cannot create", tmp);
  auto write_all = [&](const char* d, size_t n) -> bool {
    while (n > 0) {
      ssize_t w = ::write(fd, d, n);
      if (w < 0) {
        if (errno == EINTR) continue;
        return false;
      }
      d += w;
      n -= static_cast<size_t>(w);
    }
    return true;
  };
  if (!write_all(head.data().data(), head.data().size()) || !write_all(p.data(), p.size()) ||
      !write_all(kEnd, sizeof(kEnd))) {
    absl::Status st = Errno("cannot write", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return st;
  }
  if (::fsync(fd) != 0) {
    absl::Status st = Errno("cannot fsync", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return st;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    absl::Status st = Errno("cannot rename to", path);
    ::unlink(tmp.c_str());
    return st;
  }
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return absl::OkStatus();
}

absl::StatusOr<Sections> ReadCheckpointFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (all.size() < kHeader + sizeof(kEnd))
    return absl::DataLossError(absl::StrCat(path, ": truncated (", all.size(), " bytes, header needs ", kHeader + 8, ")"));
  if (std::memcmp(all.data(), kMagic, 8) != 0) return absl::DataLossError(absl::StrCat(path, ": not a checkpoint (bad magic)"));
  uint32_t version = 0;
  uint64_t len = 0, sum = 0;
  std::memcpy(&version, all.data() + 8, 4);
  std::memcpy(&len, all.data() + 12, 8);
  std::memcpy(&sum, all.data() + 20, 8);
  if (version != kVersion)
    return absl::DataLossError(absl::StrCat(path, ": version ", version, ", this build reads ", kVersion));
  if (all.size() != kHeader + len + sizeof(kEnd))
    return absl::DataLossError(absl::StrCat(path, ": truncated or padded (", all.size(), " bytes, header says ",
                                            kHeader + len + sizeof(kEnd), ")"));
  if (std::memcmp(all.data() + kHeader + len, kEnd, 8) != 0)
    return absl::DataLossError(absl::StrCat(path, ": bad end marker"));
  if (Fnv1a64(all.data() + kHeader, len) != sum)
    return absl::DataLossError(absl::StrCat(path, ": checksum mismatch (corrupted)"));
  std::string payload = all.substr(kHeader, len);
  BinaryReader r(payload, path);
  uint32_t n = 0;
  absl::Status st = r.Pod(&n);
  if (!st.ok()) return st;
  Sections s;
  for (uint32_t i = 0; i < n; ++i) {
    std::string name, data;
    if (!(st = r.Str(&name)).ok()) return st;
    if (!(st = r.Str(&data)).ok()) return st;
    s[name] = std::move(data);
  }
  return s;
}

std::string CheckpointFileName(int64_t iteration) { return absl::StrFormat("ckpt-%010d.e2ck", iteration); }

std::vector<std::string> ListCheckpoints(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.size() == 20 && name.rfind("ckpt-", 0) == 0 && name.substr(15) == ".e2ck") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end(), std::greater<std::string>());
  return files;
}

absl::Status PruneCheckpoints(const std::string& dir, int keep_last) {
  std::vector<std::string> files = ListCheckpoints(dir);
  for (size_t i = static_cast<size_t>(std::max(keep_last, 0)); i < files.size(); ++i) {
    std::error_code ec;
    std::filesystem::remove(files[i], ec);
    if (ec) return absl::InternalError(absl::StrCat("cannot remove ", files[i], ": ", ec.message()));
  }
  return absl::OkStatus();
}

std::map<std::string, std::string> EmbeddedRunFiles(const Sections& sections) {
  std::map<std::string, std::string> files;
  for (const auto& [name, data] : sections) {
    // Names become file names: only [a-z0-9_] (task names), never a path.
    const bool safe = std::all_of(name.begin(), name.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    });
    const bool env = safe && (name == kEnvConfigSection || name.rfind(std::string(kEnvConfigSection) + "_", 0) == 0);
    if (name == kRunConfigSection) {
      files["config.json"] = data;
    } else if (env) {
      files[name + ".json"] = data;
    }
  }
  return files;
}

}  // namespace e2eaff::learner
