// The dashboard page's files, compiled into the server (generated at build
// time by cmake/EmbedFiles.cmake from dashboard/ and the libraries npm
// vendored there), so an installed e2eaff-server serves its page from
// anywhere and the page loads nothing from outside.
#pragma once

#include <string_view>
#include <vector>

namespace e2eaff::server {

struct DashboardAsset {
  const char* path;  // URL path: "/" or "/static/<name>"
  std::string_view data;
};

const std::vector<DashboardAsset>& DashboardAssets();

}  // namespace e2eaff::server
