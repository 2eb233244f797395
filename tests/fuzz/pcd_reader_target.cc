// Fuzz target of the PCD reader (geometry/pcd_io.h).
//
// Input: PCD bytes. Checks, for every accepted cloud: every point finite,
// the points plus the dropped ones are WIDTH x HEIGHT, and an ascii
// rewrite of the accepted points (FIELDS x y z) parses back to the same
// floats.
#include <cmath>
#include <cstdio>
#include <string>

#include "absl/strings/str_cat.h"
#include "geometry/pcd_io.h"
#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {

int PcdReaderTarget(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  auto c = geometry::ParsePcd(bytes, "fuzz.pcd");
  if (!c.ok()) {
    FuzzCheck(!c.status().message().empty(), "a rejection without a message");
    return 0;
  }
  FuzzCheck(static_cast<int64_t>(c->points.size()) + c->dropped_nonfinite == c->width * c->height,
            absl::StrCat(c->points.size(), " points + ", c->dropped_nonfinite, " dropped != ", c->width, " x ",
                         c->height));
  std::string again = absl::StrCat("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH ", c->points.size(),
                                   "\nHEIGHT 1\nDATA ascii\n");
  for (const auto& p : c->points) {
    FuzzCheck(p.allFinite(), "an accepted point is not finite");
    char line[96];
    std::snprintf(line, sizeof line, "%.9g %.9g %.9g\n", p.x(), p.y(), p.z());
    again += line;
  }
  auto back = geometry::ParsePcd(again, "again.pcd");
  FuzzCheck(back.ok(), absl::StrCat("the rewrite does not parse: ", back.ok() ? "" : back.status().ToString()));
  FuzzCheck(back->points.size() == c->points.size(), "the rewrite has another point count");
  for (size_t i = 0; i < c->points.size(); ++i) FuzzCheck(back->points[i] == c->points[i], "a point changed");
  return 0;
}

}  // namespace e2eaff::fuzz
