// PLY point-cloud writing (ASCII and binary little-endian) and reading back.
//
// Writer output is a standard PLY that MeshLab / CloudCompare open:
//   ply / format ascii 1.0 | binary_little_endian 1.0 / comment e2eaff /
//   element vertex N / property float x, y, z /
//   [property uchar red, green, blue] / property float NAME ... /
//   property uchar NAME ... / end_header
// followed by N vertex records in that property order. ASCII floats use
// "%.9g" (exact float round trip); output bytes are deterministic.
// Property names must be non-empty [A-Za-z0-9_] and distinct from each other
// and from x, y, z, red, green, blue; every array must have N entries.
// Reader: accepts `element vertex` files (ascii / binary_little_endian) whose
// vertex properties are scalar float/double/uchar/int/... (other elements,
// e.g. faces, must come after vertex and are ignored); x/y/z go to points,
// red/green/blue (all three uchar) to colors, other float-like ones (a float
// "red" included) to float_properties
// and uchar ones to uchar_properties. Errors name the file and the header line
// or the vertex index. Thread-compatible.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

enum class PlyFormat { kAscii, kBinaryLittleEndian };

struct PlyFloatProperty {
  std::string name;
  std::vector<float> values;
};
struct PlyUcharProperty {
  std::string name;
  std::vector<uint8_t> values;
};

struct PlyPointCloud {
  Points points;
  std::vector<std::array<uint8_t, 3>> colors;  // empty or one per point.
  std::vector<PlyFloatProperty> float_properties;
  std::vector<PlyUcharProperty> uchar_properties;
};

absl::StatusOr<std::string> FormatPly(const PlyPointCloud& cloud, PlyFormat format);
absl::Status WritePlyFile(const std::string& path, const PlyPointCloud& cloud, PlyFormat format);

absl::StatusOr<PlyPointCloud> ParsePly(const std::string& bytes, const std::string& source_name);
absl::StatusOr<PlyPointCloud> ReadPlyFile(const std::string& path);

}  // namespace e2eaff::geometry
