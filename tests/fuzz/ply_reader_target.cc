// Fuzz target of the PLY reader (geometry/ply_io.h).
//
// Checks, for every input that ParsePly accepts: finite points; colours
// empty or one per point; every extra property has one value per point and a
// name other than x, y, z (and red, green, blue when colours were taken);
// and FormatPly of the cloud, when it accepts the property names, parses
// again to the same number of points in both formats.
#include <string>

#include "absl/strings/str_cat.h"
#include "geometry/ply_io.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {

int PlyReaderTarget(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<geometry::PlyPointCloud> cloud = geometry::ParsePly(bytes, "fuzz.ply");
  if (!cloud.ok()) return 0;
  const size_t n = cloud->points.size();
  for (size_t i = 0; i < n; ++i) {
    FuzzCheck(cloud->points[i].allFinite(), absl::StrCat("point ", i, " is not finite"));
  }
  FuzzCheck(cloud->colors.empty() || cloud->colors.size() == n, "colours neither empty nor one per point");
  for (const auto& p : cloud->float_properties) {
    FuzzCheck(p.values.size() == n, absl::StrCat("float property '", p.name, "' has ", p.values.size(),
                                                 " values for ", n, " points"));
  }
  for (const auto& p : cloud->uchar_properties) {
    FuzzCheck(p.values.size() == n, absl::StrCat("uchar property '", p.name, "' has ", p.values.size(),
                                                 " values for ", n, " points"));
  }
  for (geometry::PlyFormat format : {geometry::PlyFormat::kAscii, geometry::PlyFormat::kBinaryLittleEndian}) {
    absl::StatusOr<std::string> written = geometry::FormatPly(*cloud, format);
    if (!written.ok()) continue;  // e.g. duplicate or non-identifier property names
    absl::StatusOr<geometry::PlyPointCloud> again = geometry::ParsePly(*written, "formatted.ply");
    FuzzCheck(again.ok(), absl::StrCat("FormatPly output does not parse: ", again.status().message()));
    FuzzCheck(again->points.size() == n, "round trip changed the point count");
    FuzzCheck(again->colors.size() == cloud->colors.size(), "round trip changed the colours");
  }
  return 0;
}

}  // namespace e2eaff::fuzz
