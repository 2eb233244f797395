#include "cli/mesh_import.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace e2eaff::cli {
namespace {

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

// True when the PLY header declares a face element with at least one face.
absl::StatusOr<bool> PlyHasFaces(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read '", path, "'"));
  std::string line;
  for (int i = 0; i < 1000 && std::getline(in, line); ++i) {
    const absl::string_view l = absl::StripAsciiWhitespace(line);
    if (l == "end_header") return false;
    std::vector<absl::string_view> tok = absl::StrSplit(l, ' ', absl::SkipEmpty());
    int64_t n = 0;
    if (tok.size() == 3 && tok[0] == "element" && tok[1] == "face" && absl::SimpleAtoi(tok[2], &n)) return n > 0;
  }
  return absl::InvalidArgumentError(absl::StrCat(path, ": no end_header in its first 1000 lines (is it a PLY file?)"));
}

}  // namespace

absl::StatusOr<InputKind> InputKindOf(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".obj") return InputKind::kObj;
  if (ext == ".pcd") return InputKind::kPcdCloud;
  if (ext == ".ply") {
    auto faces = PlyHasFaces(path);
    if (!faces.ok()) return faces.status();
    return *faces ? InputKind::kAssimpMesh : InputKind::kPlyCloud;
  }
  return InputKind::kAssimpMesh;
}

absl::StatusOr<std::vector<NamedMesh>> ImportMeshGroups(const std::string& path) {
  Assimp::Importer importer;
  // Points and lines carry no surface to sample.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_PreTransformVertices |
                aiProcess_JoinIdenticalVertices);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": the mesh importer (assimp) cannot read it: ", importer.GetErrorString()));
  }
  std::vector<NamedMesh> out;
  int64_t triangles = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* am = scene->mMeshes[m];
    NamedMesh g;
    g.name = am->mName.length > 0 ? std::string(am->mName.C_Str()) : absl::StrCat("mesh", m);
    g.mesh.vertices.reserve(am->mNumVertices);
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      g.mesh.vertices.emplace_back(am->mVertices[v].x, am->mVertices[v].y, am->mVertices[v].z);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;
      g.mesh.triangles.emplace_back(static_cast<int>(face.mIndices[0]), static_cast<int>(face.mIndices[1]),
                                    static_cast<int>(face.mIndices[2]));
    }
    if (g.mesh.triangles.empty()) continue;
    triangles += static_cast<int64_t>(g.mesh.triangles.size());
    out.push_back(std::move(g));
  }
  if (triangles == 0) return absl::InvalidArgumentError(absl::StrCat(path, ": the file holds no triangles"));
  return out;
}

}  // namespace e2eaff::cli
