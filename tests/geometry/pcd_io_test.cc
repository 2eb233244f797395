// The PCD reader (geometry/pcd_io.h): ascii and binary bodies, skipped
// fields, non-finite points dropped, and every header defect named.
#include <cmath>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "geometry/pcd_io.h"

namespace e2eaff::geometry {
namespace {

std::string Header(const std::string& fields, const std::string& size, const std::string& type, int n,
                   const std::string& data, const std::string& count = "") {
  std::string h = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " + size +
                  "\nTYPE " + type + "\n";
  if (!count.empty()) h += "COUNT " + count + "\n";
  h += "WIDTH " + std::to_string(n) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(n) +
       "\nDATA " + data + "\n";
  return h;
}

TEST(Pcd, AsciiWithExtraFieldsAndNanPoints) {
  const std::string text = Header("x y z rgb normal", "4 4 4 4 4", "F F F U F", 3, "ascii", "1 1 1 1 3") +
                           "0.1 0.2 0.3 4278190080 0 0 1\nnan nan nan 0 0 0 1\n-1 2.5e-1 3 7 1 0 0\n";
  auto c = ParsePcd(text, "a.pcd");
  ASSERT_TRUE(c.ok()) << c.status();
  ASSERT_EQ(c->points.size(), 2u);
  EXPECT_EQ(c->dropped_nonfinite, 1);
  EXPECT_FLOAT_EQ(c->points[0].z(), 0.3f);
  EXPECT_FLOAT_EQ(c->points[1].y(), 0.25f);
  EXPECT_EQ(c->width, 3);
}

TEST(Pcd, BinaryEqualsAscii) {
  const float pts[3][3] = {{0.5f, -1.f, 2.f}, {NAN, NAN, NAN}, {3.f, 4.f, 5.f}};
  std::string bin = Header("x y z intensity", "4 4 4 2", "F F F U", 3, "binary");
  for (const auto& p : pts) {
    char rec[14];
    std::memcpy(rec, p, 12);
    const uint16_t i = 9;
    std::memcpy(rec + 12, &i, 2);
    bin.append(rec, 14);
  }
  auto b = ParsePcd(bin, "b.pcd");
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(b->points.size(), 2u);
  EXPECT_EQ(b->dropped_nonfinite, 1);
  EXPECT_FLOAT_EQ(b->points[1].x(), 3.f);
  // Double-precision coordinates.
  std::string dbl = Header("x y z", "8 8 8", "F F F", 1, "binary");
  const double d[3] = {1.25, 2.5, -3.75};
  dbl.append(reinterpret_cast<const char*>(d), sizeof d);
  auto e = ParsePcd(dbl, "d.pcd");
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_FLOAT_EQ(e->points[0].z(), -3.75f);
}

TEST(Pcd, DefectsAreNamed) {
  struct Case {
    std::string name, text, message;
  };
  const std::string ok_head = Header("x y z", "4 4 4", "F F F", 2, "ascii");
  const std::vector<Case> cases = {
      {"no z", Header("x y", "4 4", "F F", 1, "ascii") + "1 2\n", "x, y and z"},
      {"compressed", Header("x y z", "4 4 4", "F F F", 1, "binary_compressed"), "binary_compressed"},
      {"short ascii", ok_head + "1 2 3\n", "1 of 2 points"},
      {"bad number", ok_head + "1 2 3\n4 five 6\n", "'five'"},
      {"value count", ok_head + "1 2 3\n4 5\n", "2 values, expected 3"},
      {"short binary", Header("x y z", "4 4 4", "F F F", 2, "binary") + std::string(12, '\0'), "need 24"},
      {"size count", "FIELDS x y z\nSIZE 4 4\n", "2 values for 3 FIELDS"},
      {"bad type", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\n", "'Q'"},
      {"points differ", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 3\nDATA ascii\n", "POINTS 3"},
      {"integer x", Header("x y z", "4 4 4", "I F F", 1, "ascii") + "1 2 3\n", "TYPE F"},
      {"half float", Header("x y z", "2 4 4", "F F F", 1, "binary") + std::string(10, '\0'), "SIZE 4 or 8"},
      {"not pcd", "ply\nformat ascii 1.0\n", "unknown header keyword"},
      {"no data", "FIELDS x y z\n", "without a DATA line"},
  };
  for (const Case& c : cases) {
    auto r = ParsePcd(c.text, "bad.pcd");
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_NE(r.status().message().find("bad.pcd"), std::string::npos) << c.name << ": " << r.status();
    EXPECT_NE(r.status().message().find(c.message), std::string::npos) << c.name << ": " << r.status();
  }
}

}  // namespace
}  // namespace e2eaff::geometry
