#include "geometry/ply_io.h"

#include <random>

#include <gtest/gtest.h>

namespace e2eaff::geometry {
namespace {

PlyPointCloud MakeCloud() {
  PlyPointCloud c;
  for (int i = 0; i < 5; ++i) {
    c.points.emplace_back(0.1f * i, -0.3f * i, 1.0f / (i + 3));
    c.colors.push_back({static_cast<uint8_t>(50 * i), 7, 255});
  }
  c.float_properties.push_back({"score", {0.f, 0.25f, 0.5f, 0.75f, 1.f}});
  c.uchar_properties.push_back({"mask", {0, 1, 1, 0, 1}});
  return c;
}

void ExpectSame(const PlyPointCloud& a, const PlyPointCloud& b) {
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) EXPECT_EQ(a.points[i], b.points[i]);  // exact
  EXPECT_EQ(a.colors, b.colors);
  ASSERT_EQ(b.float_properties.size(), 1u);
  EXPECT_EQ(b.float_properties[0].name, "score");
  EXPECT_EQ(b.float_properties[0].values, a.float_properties[0].values);
  ASSERT_EQ(b.uchar_properties.size(), 1u);
  EXPECT_EQ(b.uchar_properties[0].name, "mask");
  EXPECT_EQ(b.uchar_properties[0].values, a.uchar_properties[0].values);
}

TEST(PlyTest, AsciiHeaderIsStandardAndRoundTrips) {
  const PlyPointCloud c = MakeCloud();
  absl::StatusOr<std::string> s = FormatPly(c, PlyFormat::kAscii);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->substr(0, s->find("end_header")),
            "ply\nformat ascii 1.0\ncomment e2eaff\nelement vertex 5\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
            "property float score\nproperty uchar mask\n");
  EXPECT_NE(s->find("end_header\n0 -0 0.333333343 0 7 255 0 0\n"), std::string::npos) << *s;
  absl::StatusOr<PlyPointCloud> back = ParsePly(*s, "a.ply");
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSame(c, *back);
}

TEST(PlyTest, BinaryRoundTripsThroughFile) {
  const PlyPointCloud c = MakeCloud();
  const std::string path = ::testing::TempDir() + "/ply_test.ply";
  ASSERT_TRUE(WritePlyFile(path, c, PlyFormat::kBinaryLittleEndian).ok());
  absl::StatusOr<PlyPointCloud> back = ReadPlyFile(path);
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSame(c, *back);
  absl::StatusOr<std::string> s = FormatPly(c, PlyFormat::kBinaryLittleEndian);
  const size_t body = s->find("end_header\n") + 11;
  EXPECT_EQ(s->size() - body, 5u * (12 + 3 + 4 + 1));
}

TEST(PlyTest, RejectsBadInput) {
  PlyPointCloud c = MakeCloud();
  c.float_properties[0].values.pop_back();
  absl::StatusOr<std::string> s = FormatPly(c, PlyFormat::kAscii);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("'score' has 4 values for 5 points"), std::string::npos);
  c = MakeCloud();
  c.uchar_properties[0].name = "red";
  EXPECT_FALSE(FormatPly(c, PlyFormat::kAscii).ok());
  c = MakeCloud();
  c.uchar_properties[0].name = "bad name";
  EXPECT_FALSE(FormatPly(c, PlyFormat::kAscii).ok());
  absl::StatusOr<PlyPointCloud> r = ParsePly("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                                             "property float y\nproperty float z\nend_header\n1 2 3\n4 5\n",
                                             "b.ply");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("b.ply:9: vertex 1 has 2 values, expected 3"), std::string::npos)
      << r.status();
  EXPECT_FALSE(ParsePly("obj\n", "c.ply").ok());
  r = ParsePly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
               "property float z\nproperty uchar mask\nend_header\n1 2 3 300\n", "e.ply");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("e.ply:9: vertex 0 property 'mask': value 300 outside [0, 255]"),
            std::string::npos) << r.status();
  EXPECT_FALSE(ParsePly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                        "property float z\nend_header\n1 nan 3\n", "f.ply").ok());
  EXPECT_FALSE(ParsePly("ply\nformat binary_little_endian 1.0\nelement vertex 9\nproperty float x\n"
                        "property float y\nproperty float z\nend_header\nabc", "d.ply").ok());
}

// Found by the fuzz targets (tests/fuzz/corpus/ply_reader/): a vertex count
// whose byte size wraps 64 bits passed the size check and the reader ran past
// the buffer; float red/green/blue of 300 were narrowed to bytes (undefined).
TEST(PlyTest, ForgedBinaryCountIsRejected) {
  const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 4611686018427387904\n"
                             "property float x\nproperty float y\nproperty float z\nend_header\n";
  absl::StatusOr<PlyPointCloud> r = ParsePly(header + std::string(24, '\0'), "w.ply");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("fewer than 4611686018427387904 vertices"), std::string::npos) << r.status();
}

TEST(PlyTest, NonUcharColoursAreOrdinaryProperties) {
  absl::StatusOr<PlyPointCloud> r =
      ParsePly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
               "property float z\nproperty float red\nproperty float green\nproperty float blue\nend_header\n"
               "0 0 0 300 -5 1\n", "c.ply");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->colors.empty());
  ASSERT_EQ(r->float_properties.size(), 3u);
  EXPECT_EQ(r->float_properties[0].name, "red");
  EXPECT_EQ(r->float_properties[0].values, std::vector<float>{300.f});
}

}  // namespace
}  // namespace e2eaff::geometry

namespace e2eaff::geometry {
namespace {

TEST(PlyTest, MutatedInputNeverCrashes) {
  PlyPointCloud c = MakeCloud();
  const std::string bases[2] = {*FormatPly(c, PlyFormat::kAscii), *FormatPly(c, PlyFormat::kBinaryLittleEndian)};
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 2000; ++trial) {
    std::string s = bases[trial % 2];
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const size_t pos = rng() % s.size();
      if (rng() % 2) {
        s[pos] = static_cast<char>(rng() % 256);
      } else {
        s.erase(pos, 1 + rng() % 8);
      }
      if (s.empty()) s = "p";
    }
    absl::StatusOr<PlyPointCloud> r = ParsePly(s, "fuzz.ply");
    if (r.ok()) {
      for (const auto& p : r->float_properties) ASSERT_EQ(p.values.size(), r->points.size());
      for (const auto& p : r->uchar_properties) ASSERT_EQ(p.values.size(), r->points.size());
    }
  }
}

}  // namespace
}  // namespace e2eaff::geometry
