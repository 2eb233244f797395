// PCD point clouds (the Point Cloud Library's format, v0.7; what depth-camera
// pipelines write): the x, y, z fields of DATA ascii or binary files.
//
// Contract: ParsePcd accepts a header of VERSION (optional), FIELDS, SIZE,
// TYPE, COUNT (optional, default 1 each), WIDTH, HEIGHT, VIEWPOINT
// (optional, ignored), POINTS (optional, must equal WIDTH x HEIGHT when
// given) and DATA ascii | binary, in that order as PCL writes them, '#'
// comment lines anywhere in the header. It needs fields x, y and z of TYPE
// F (float, SIZE 4 or 8); other fields of any TYPE F / I / U and SIZE 1, 2,
// 4, 8 are skipped. Points with a non-finite coordinate (how organised
// clouds mark pixels without depth) are dropped and counted, not errors.
// DATA binary_compressed is rejected with a message saying so (convert with
// pcl_convert_pcd_ascii_binary). Every other defect - an unknown header
// line, counts that disagree, a short body, a bad number - is an
// INVALID_ARGUMENT naming the source and the line or point. Pure function.
// Units: whatever the file holds (metres by PCL's convention).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "geometry/labeled_cloud.h"

namespace e2eaff::geometry {

struct PcdCloud {
  Points points;               // the finite points, in file order
  int64_t dropped_nonfinite = 0;
  int64_t width = 0, height = 0;  // as the header says (height > 1: organised)
};

absl::StatusOr<PcdCloud> ParsePcd(std::string_view bytes, std::string_view source_name);
absl::StatusOr<PcdCloud> ReadPcdFile(const std::string& path);

}  // namespace e2eaff::geometry
