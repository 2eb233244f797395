#include "geometry/obj_io.h"

#include <fstream>
#include <random>

#include <gtest/gtest.h>

namespace e2eaff::geometry {
namespace {

absl::StatusOr<ObjModel> Parse(const std::string& text) { return ParseObj(text, "t.obj"); }

void ExpectError(const std::string& text, const std::string& fragment) {
  absl::StatusOr<ObjModel> m = Parse(text);
  ASSERT_FALSE(m.ok()) << "expected error containing '" << fragment << "' for:\n" << text;
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(m.status().message().find(fragment), std::string::npos)
      << "message: " << m.status().message() << "\nexpected: " << fragment;
}

TEST(ObjReadTest, GroupsPolygonsIndexFormsAndIgnoredStatements) {
  const std::string text =
      "# comment line\r\n"
      "mtllib scene.mtl\r\n"
      "o first\r\n"
      "v 0 0 0\r\n"
      "v 1 0 0\r\n"
      "v 1 1 0\r\n"
      "v 0 1 0\r\n"
      "vt 0 0\r\nvt 1 0\r\nvt 1 1\r\nvt 0 1\r\n"
      "vn 0 0 1\r\n"
      "usemtl wood\r\n"
      "s off\r\n"
      "f 1/1/1 2/2/1 3/3/1 4/4/1   # a quad, fan-triangulated\r\n"
      "g second part\r\n"
      "v 0 0 1\n"
      "v 2 0 1\n"
      "v 0 2 1\n"
      "f -3//1 -2//1 -1//1\n"
      "f 5/1 6/2 7/3\n"
      "g empty_group\n"
      "o third\n"
      "v 0 0 5\nv 1 0 5\nv 0 0 6\nv 1 0 6\nv 0.5 0 7\n"
      "f 8 9 11 12 10\n";  // pentagon -> 3 triangles
  absl::StatusOr<ObjModel> m = Parse(text);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->groups.size(), 3u);
  EXPECT_EQ(m->groups[0].name, "first");
  EXPECT_EQ(m->groups[0].mesh.vertices.size(), 4u);
  EXPECT_EQ(m->groups[0].mesh.triangles.size(), 2u);
  EXPECT_NEAR(SurfaceArea(m->groups[0].mesh), 1.0, 1e-12);
  EXPECT_EQ(m->groups[0].mesh.triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(m->groups[1].name, "second part");
  EXPECT_EQ(m->groups[1].mesh.vertices.size(), 3u);  // compact per group
  EXPECT_EQ(m->groups[1].mesh.triangles.size(), 2u);
  EXPECT_NEAR(SurfaceArea(m->groups[1].mesh), 4.0, 1e-12);
  EXPECT_EQ(m->groups[2].name, "third");  // empty_group renamed by 'o', not kept
  EXPECT_EQ(m->groups[2].mesh.triangles.size(), 3u);
  EXPECT_TRUE(m->groups[0].vertex_colors.empty());
  EXPECT_EQ(m->degenerate_triangles_dropped, 0);
  const TriangleMesh merged = m->Merged();
  EXPECT_EQ(merged.vertices.size(), 12u);
  EXPECT_EQ(merged.triangles.size(), 7u);
  EXPECT_TRUE(ValidateMesh(merged).ok());
  EXPECT_NEAR(m->SurfaceArea(), SurfaceArea(merged), 1e-12);
  EXPECT_NEAR(m->ComputeAabb().max.z(), 7.0, 1e-12);
}

TEST(ObjReadTest, FacesBeforeAnyGroupAndVertexColours) {
  absl::StatusOr<ObjModel> m = Parse(
      "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 5 5 5\n"
      "f 1 2 3\n");
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->groups.size(), 1u);
  EXPECT_EQ(m->groups[0].name, "default");
  ASSERT_EQ(m->groups[0].vertex_colors.size(), 3u);
  EXPECT_FLOAT_EQ(m->groups[0].vertex_colors[1].y(), 1.0f);
  // A group mixing coloured and uncoloured vertices gets no colours.
  absl::StatusOr<ObjModel> mixed = Parse("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  ASSERT_TRUE(mixed.ok());
  EXPECT_TRUE(mixed->groups[0].vertex_colors.empty());
  // Backslash continuation.
  absl::StatusOr<ObjModel> cont = Parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n 2 3\n");
  ASSERT_TRUE(cont.ok()) << cont.status();
  EXPECT_EQ(cont->groups[0].mesh.triangles.size(), 1u);
}

TEST(ObjReadTest, DegenerateFacesDroppedAndCounted) {
  absl::StatusOr<ObjModel> m = Parse(
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\n"
      "f 1 2 3\n"
      "f 1 2 4\n"     // collinear: zero area
      "f 1 1 2\n");   // repeated vertex
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->groups[0].mesh.triangles.size(), 1u);
  EXPECT_EQ(m->degenerate_triangles_dropped, 2);
  EXPECT_EQ(m->first_degenerate_line, 6);
  ExpectError("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
              "t.obj: all 1 triangles are degenerate (zero area), first at line 4");
}

TEST(ObjReadTest, ErrorsNameFileLineAndProblem) {
  ExpectError("", "t.obj: file is empty");
  ExpectError("# only a comment\n\n", "t.obj: file is empty");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\np 1 2 3\n", "t.obj: no faces: only 1 point ('p', first at line 4)");
  ExpectError("v 0 0 0\nv 1 0 0\nl 1 2\n", "first at line 3) elements");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "t.obj: no faces ('f' statements); 3 vertices");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
              "t.obj:4: face: vertex index 4 out of range (3 defined so far)");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", "t.obj:4: face: vertex index -4 out of range");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "t.obj:4: face: vertex index 0");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n",
              "t.obj:4: face: texture coordinate index 1 out of range");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//2 2//1 3//1\n",
              "t.obj:5: face: normal index 2 out of range");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "t.obj:4: face has 2 corner(s)");
  ExpectError("v 0 0 0\nv 1 nan 0\n", "t.obj:2: 'v': non-finite value 'nan'");
  ExpectError("v 0 0 0\nv 1 inf 0\n", "t.obj:2: 'v': non-finite value 'inf'");
  ExpectError("v 0 0 abc\n", "t.obj:1: 'v': cannot parse number 'abc'");
  ExpectError("v 0 0\n", "t.obj:1: 'v' needs 3 coordinates");
  ExpectError("v 0 0 0 1 1\n", "t.obj:1: 'v' needs 3 coordinates");
  ExpectError("v 0 0 0\nvn 0 1\n", "t.obj:2: 'vn' needs 3 numbers");
  ExpectError("v 0 0 0\nvt 0.5 nan\n", "t.obj:2: 'vt': non-finite value 'nan'");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\ng\nf 1 2 3\nl 1 2\nf 1 2 3 # comment\nf 1 2 3 4\n",
              "t.obj:8: face: vertex index 4 out of range (3 defined so far)");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/x 2 3\n", "t.obj:4: face: cannot parse texture coordinate index 'x'");
  ExpectError("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n", "t.obj:4: face corner '1/1/1/1'");
  ExpectError("\x89PNG\r\n\x1a\n", "t.obj:1: unknown statement");
  ExpectError("v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 9\r\n", "t.obj:4: face: vertex index 9");
}

TEST(ObjReadTest, MissingFileIsNotFound) {
  absl::StatusOr<ObjModel> m = ReadObjFile("/nonexistent/dir/x.obj");
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(m.status().message().find("/nonexistent/dir/x.obj"), std::string::npos);
}

TEST(ObjWriteTest, DeterministicBytesAndRoundTrip) {
  ObjModel model;
  model.groups.push_back({"panel", MakeBoxMesh(Eigen::Vector3d(0.1, 0.25, 1.0 / 3.0)), {}});
  ObjGroup colored{"handle", MakeBoxMesh(Eigen::Vector3d::Constant(0.01),
                                         Eigen::Isometry3d(Eigen::Translation3d(0.3, 0, 0))), {}};
  colored.vertex_colors.assign(8, Eigen::Vector3f(0.5f, 0.25f, 1.0f));
  model.groups.push_back(colored);
  const std::string a = FormatObj(model);
  EXPECT_EQ(a, FormatObj(model));
  EXPECT_EQ(a.substr(0, 17), "# e2eaff\no panel\n");
  EXPECT_NE(a.find("v -0.1 -0.25 -0.333333333\n"), std::string::npos) << a.substr(0, 200);
  const std::string path = ::testing::TempDir() + "/obj_write_test.obj";
  ASSERT_TRUE(WriteObjFile(path, model).ok());
  absl::StatusOr<ObjModel> back = ReadObjFile(path);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->groups.size(), 2u);
  EXPECT_EQ(back->groups[0].name, "panel");
  EXPECT_EQ(back->groups[1].name, "handle");
  EXPECT_EQ(back->groups[1].vertex_colors.size(), 8u);
  for (size_t g = 0; g < 2; ++g) {
    EXPECT_EQ(back->groups[g].mesh.triangles, model.groups[g].mesh.triangles);
    for (size_t i = 0; i < 8; ++i) {
      EXPECT_TRUE(back->groups[g].mesh.vertices[i].isApprox(model.groups[g].mesh.vertices[i], 1e-8));
    }
    EXPECT_TRUE(IsClosedManifold(back->groups[g].mesh));
  }
  EXPECT_EQ(FormatObj(*back), a);  // stable under a round trip
}

}  // namespace
}  // namespace e2eaff::geometry

namespace e2eaff::geometry {
namespace {

// Random mutations of a valid file never crash and never yield an OK model
// with out-of-range indices or non-finite vertices.
TEST(ObjReadTest, MutatedInputNeverCrashes) {
  const std::string base =
      "o a\nv 0 0 0\nv 1 0 0 0.5 0.5 0.5\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
      "f 1/1/1 2/1/1 3/1/1 4/1/1\ng b\nv 0 0 1\nf -1 -2 -3\nf 5//1 1//1 2//1\n";
  std::mt19937_64 rng(123);
  const char alphabet[] = "0123456789-+./ \n\r\tvfogenaix#\\e";
  int ok = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string s = base;
    const int edits = 1 + static_cast<int>(rng() % 6);
    for (int e = 0; e < edits; ++e) {
      const size_t pos = rng() % (s.size() + 1);
      switch (rng() % 3) {
        case 0: s.insert(pos, 1, alphabet[rng() % (sizeof(alphabet) - 1)]); break;
        case 1: if (pos < s.size()) s.erase(pos, 1); break;
        default: if (pos < s.size()) s[pos] = static_cast<char>(rng() % 256); break;
      }
    }
    absl::StatusOr<ObjModel> m = ParseObj(s, "fuzz.obj");
    if (!m.ok()) {
      EXPECT_NE(m.status().message().find("fuzz.obj"), std::string::npos);
      continue;
    }
    ++ok;
    ASSERT_FALSE(m->groups.empty());
    for (const ObjGroup& g : m->groups) {
      ASSERT_TRUE(ValidateMesh(g.mesh).ok());
      ASSERT_FALSE(g.mesh.triangles.empty());
    }
  }
  EXPECT_GT(ok, 100);  // many mutations stay valid (e.g. changed digits)
}

}  // namespace
}  // namespace e2eaff::geometry
