// Helpers for the assets tests: fresh temporary directories and file hashing.
#pragma once

#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "assets/content_hash.h"

namespace e2eaff::assets::testing {

inline std::string FreshDir(const std::string& name) {
  static int counter = 0;
  const std::string dir = ::testing::TempDir() + "/e2eaff_assets_" + std::to_string(::getpid()) + "_" +
                          std::to_string(counter++) + "_" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// relative path -> SHA-256 of the bytes, for every regular file under root.
inline std::map<std::string, std::string> HashTree(const std::string& root) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    auto bytes = ReadFileToString(e.path().string());
    out[std::filesystem::relative(e.path(), root).string()] = bytes.ok() ? Sha256Hex(*bytes) : "unreadable";
  }
  return out;
}

}  // namespace e2eaff::assets::testing
