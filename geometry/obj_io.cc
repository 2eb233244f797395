#include "geometry/obj_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"

namespace e2eaff::geometry {
namespace {

constexpr const char* kIgnored[] = {"mtllib", "usemtl", "s",     "vp",      "cstype",   "deg",
                                    "bmat",   "step",   "curv",  "curv2",   "surf",     "parm",
                                    "trim",   "hole",   "scrv",  "sp",      "end",      "con",
                                    "mg",     "lod",    "usemap", "maplib", "shadow_obj",
                                    "trace_obj", "ctech", "stech", "bevel", "c_interp",
                                    "d_interp", "call", "csh"};

bool IsIgnored(absl::string_view kw) {
  for (const char* k : kIgnored) {
    if (kw == k) return true;
  }
  return false;
}

struct PendingGroup {
  std::string name;
  std::vector<Eigen::Vector3i> triangles;  // global vertex indices
};

class Parser {
 public:
  explicit Parser(absl::string_view source) : source_(source) {}
  absl::StatusOr<ObjModel> Parse(absl::string_view text);

 private:
  absl::Status Error(int line, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(source_, ":", line, ": ", what));
  }
  absl::Status FileError(absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(source_, ": ", what));
  }
  absl::Status ParseNumbers(int line, absl::string_view kw, const std::vector<absl::string_view>& tok,
                            std::vector<double>* out) const {
    out->clear();
    for (size_t i = 1; i < tok.size(); ++i) {
      double v;
      if (!absl::SimpleAtod(tok[i], &v)) {
        return Error(line, absl::StrCat("'", kw, "': cannot parse number '", tok[i], "'"));
      }
      if (!std::isfinite(v)) {
        return Error(line, absl::StrCat("'", kw, "': non-finite value '", tok[i], "'"));
      }
      out->push_back(v);
    }
    return absl::OkStatus();
  }
  // Resolves an OBJ index (1-based or negative relative) against `count`.
  absl::Status ResolveIndex(int line, absl::string_view what, absl::string_view text, int64_t count,
                            int* out) const {
    int64_t idx;
    if (!absl::SimpleAtoi(text, &idx)) {
      return Error(line, absl::StrCat("face: cannot parse ", what, " index '", text, "'"));
    }
    if (idx == 0) return Error(line, absl::StrCat("face: ", what, " index 0 (OBJ indices start at 1)"));
    const int64_t resolved = idx > 0 ? idx - 1 : count + idx;
    if (resolved < 0 || resolved >= count) {
      return Error(line, absl::StrCat("face: ", what, " index ", idx, " out of range (", count,
                                      " defined so far)"));
    }
    *out = static_cast<int>(resolved);
    return absl::OkStatus();
  }

  std::string source_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3f> colors_;
  std::vector<uint8_t> has_color_;
  int64_t num_texcoords_ = 0, num_normals_ = 0;
};

bool IsDegenerate(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double longest = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  const double twice_area = (b - a).cross(c - a).norm();
  return !(twice_area > 2e-12 * longest);
}

absl::StatusOr<ObjModel> Parser::Parse(absl::string_view text) {
  std::vector<PendingGroup> groups;
  ObjModel model;
  int num_faces_total = 0, num_points = 0, first_point_line = 0, num_lines = 0, first_line_line = 0;
  int statements = 0;
  std::vector<double> nums;
  std::string joined;
  const std::vector<absl::string_view> raw = absl::StrSplit(text, '\n');
  for (size_t li = 0; li < raw.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    absl::string_view s = raw[li];
    if (!s.empty() && s.back() == '\r') s.remove_suffix(1);
    // Backslash continuation joins the next physical line.
    joined.clear();
    while (!s.empty() && s.back() == '\\' && li + 1 < raw.size()) {
      joined.append(s.data(), s.size() - 1);
      joined.push_back(' ');
      ++li;
      s = raw[li];
      if (!s.empty() && s.back() == '\r') s.remove_suffix(1);
    }
    if (!joined.empty()) {
      joined.append(s.data(), s.size());
      s = joined;
    }
    if (const size_t hash = s.find('#'); hash != absl::string_view::npos) s = s.substr(0, hash);
    s = absl::StripAsciiWhitespace(s);
    if (s.empty()) continue;
    const std::vector<absl::string_view> tok = absl::StrSplit(s, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const absl::string_view kw = tok[0];
    ++statements;
    if (kw == "v") {
      if (absl::Status st = ParseNumbers(line, kw, tok, &nums); !st.ok()) return st;
      if (nums.size() != 3 && nums.size() != 4 && nums.size() != 6) {
        return Error(line, absl::StrCat("'v' needs 3 coordinates (+ optional w or 3 colour values), got ",
                                        nums.size(), " numbers"));
      }
      vertices_.emplace_back(nums[0], nums[1], nums[2]);
      if (nums.size() == 6) {
        auto to_float = [](double v) {  // colours are kept as given, within float range
          return static_cast<float>(std::clamp(v, -3.4e38, 3.4e38));
        };
        colors_.emplace_back(to_float(nums[3]), to_float(nums[4]), to_float(nums[5]));
        has_color_.push_back(1);
      } else {
        colors_.emplace_back(0.f, 0.f, 0.f);
        has_color_.push_back(0);
      }
    } else if (kw == "vt") {
      if (absl::Status st = ParseNumbers(line, kw, tok, &nums); !st.ok()) return st;
      if (nums.empty() || nums.size() > 3) {
        return Error(line, absl::StrCat("'vt' needs 1 to 3 numbers, got ", nums.size()));
      }
      ++num_texcoords_;
    } else if (kw == "vn") {
      if (absl::Status st = ParseNumbers(line, kw, tok, &nums); !st.ok()) return st;
      if (nums.size() != 3) return Error(line, absl::StrCat("'vn' needs 3 numbers, got ", nums.size()));
      ++num_normals_;
    } else if (kw == "f") {
      const int corners = static_cast<int>(tok.size()) - 1;
      if (corners < 3) {
        return Error(line, absl::StrCat("face has ", corners, " corner(s); at least 3 needed"));
      }
      std::vector<int> vi(corners);
      for (int c = 0; c < corners; ++c) {
        const std::vector<absl::string_view> parts = absl::StrSplit(tok[c + 1], '/');
        if (parts.size() > 3 || parts[0].empty()) {
          return Error(line, absl::StrCat("face corner '", tok[c + 1],
                                          "' is not v, v/vt, v//vn or v/vt/vn"));
        }
        if (absl::Status st = ResolveIndex(line, "vertex", parts[0],
                                           static_cast<int64_t>(vertices_.size()), &vi[c]);
            !st.ok()) {
          return st;
        }
        int unused;
        if (parts.size() >= 2 && !parts[1].empty()) {
          if (absl::Status st = ResolveIndex(line, "texture coordinate", parts[1], num_texcoords_, &unused);
              !st.ok()) {
            return st;
          }
        }
        if (parts.size() == 3) {
          if (parts[2].empty()) {
            return Error(line, absl::StrCat("face corner '", tok[c + 1], "' has an empty normal index"));
          }
          if (absl::Status st = ResolveIndex(line, "normal", parts[2], num_normals_, &unused); !st.ok()) {
            return st;
          }
        }
      }
      if (groups.empty()) groups.push_back({"default", {}});
      for (int c = 1; c + 1 < corners; ++c) {
        ++num_faces_total;
        const Eigen::Vector3i tri(vi[0], vi[c], vi[c + 1]);
        if (IsDegenerate(vertices_[tri[0]], vertices_[tri[1]], vertices_[tri[2]])) {
          if (model.degenerate_triangles_dropped++ == 0) model.first_degenerate_line = line;
          continue;
        }
        groups.back().triangles.push_back(tri);
      }
    } else if (kw == "o" || kw == "g") {
      std::string name = tok.size() > 1 ? std::string(absl::StripAsciiWhitespace(s.substr(kw.size())))
                                        : std::string("default");
      // Consecutive o/g statements without faces in between just rename.
      if (!groups.empty() && groups.back().triangles.empty()) {
        groups.back().name = name;
      } else {
        groups.push_back({name, {}});
      }
    } else if (kw == "p") {
      if (num_points++ == 0) first_point_line = line;
    } else if (kw == "l") {
      if (num_lines++ == 0) first_line_line = line;
    } else if (!IsIgnored(kw)) {
      return Error(line, absl::StrCat("unknown statement '", kw, "'"));
    }
  }
  if (statements == 0) return FileError("file is empty (no OBJ statements)");
  if (num_faces_total == 0) {
    if (num_points > 0 || num_lines > 0) {
      return FileError(absl::StrCat("no faces: only ", num_points, " point ('p', first at line ",
                                    first_point_line, ") and ", num_lines, " line ('l', first at line ",
                                    first_line_line, ") elements"));
    }
    return FileError(absl::StrCat("no faces ('f' statements); ", vertices_.size(), " vertices"));
  }
  if (model.degenerate_triangles_dropped == num_faces_total) {
    return FileError(absl::StrCat("all ", num_faces_total,
                                  " triangles are degenerate (zero area), first at line ",
                                  model.first_degenerate_line));
  }
  // Compact per-group vertex arrays.
  std::vector<int> local(vertices_.size(), -1);
  for (PendingGroup& g : groups) {
    if (g.triangles.empty()) continue;
    ObjGroup out;
    out.name = g.name;
    // Vertices in file order (so files written by FormatObj round-trip).
    std::vector<int> used;
    for (const auto& t : g.triangles) {
      for (int c = 0; c < 3; ++c) {
        if (local[t[c]] < 0) {
          local[t[c]] = 0;
          used.push_back(t[c]);
        }
      }
    }
    std::sort(used.begin(), used.end());
    bool all_colored = true;
    for (size_t k = 0; k < used.size(); ++k) {
      local[used[k]] = static_cast<int>(k);
      out.mesh.vertices.push_back(vertices_[used[k]]);
      all_colored = all_colored && has_color_[used[k]];
    }
    for (const auto& t : g.triangles) out.mesh.triangles.emplace_back(local[t[0]], local[t[1]], local[t[2]]);
    if (all_colored) {
      for (int gi : used) out.vertex_colors.push_back(colors_[gi]);
    }
    for (int gi : used) local[gi] = -1;
    model.groups.push_back(std::move(out));
  }
  return model;
}

void AppendNumber(std::string* out, const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, v);
  out->append(buf);
}

}  // namespace

TriangleMesh ObjModel::Merged() const {
  TriangleMesh m;
  for (const ObjGroup& g : groups) AppendMesh(g.mesh, &m);
  return m;
}

double ObjModel::SurfaceArea() const {
  double a = 0;
  for (const ObjGroup& g : groups) a += geometry::SurfaceArea(g.mesh);
  return a;
}

Aabb ObjModel::ComputeAabb() const {
  Aabb box;
  for (const ObjGroup& g : groups) box.Extend(geometry::ComputeAabb(g.mesh));
  return box;
}

absl::StatusOr<ObjModel> ParseObj(std::string_view text, std::string_view source_name) {
  Parser p(absl::string_view(source_name.data(), source_name.size()));
  return p.Parse(absl::string_view(text.data(), text.size()));
}

absl::StatusOr<ObjModel> ReadObjFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open OBJ file"));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return absl::DataLossError(absl::StrCat(path, ": read error"));
  return ParseObj(ss.str(), path);
}

std::string FormatObj(const ObjModel& model) {
  std::string out = "# e2eaff\n";
  int offset = 1;
  for (const ObjGroup& g : model.groups) {
    absl::StrAppend(&out, "o ", g.name.empty() ? std::string("default") : g.name, "\n");
    const bool colors = g.vertex_colors.size() == g.mesh.vertices.size() && !g.vertex_colors.empty();
    for (size_t i = 0; i < g.mesh.vertices.size(); ++i) {
      const auto& v = g.mesh.vertices[i];
      out.append("v");
      for (int a = 0; a < 3; ++a) AppendNumber(&out, " %.9g", v[a]);
      if (colors) {
        for (int a = 0; a < 3; ++a) AppendNumber(&out, " %.6g", g.vertex_colors[i][a]);
      }
      out.push_back('\n');
    }
    for (const auto& t : g.mesh.triangles) {
      absl::StrAppend(&out, "f ", t[0] + offset, " ", t[1] + offset, " ", t[2] + offset, "\n");
    }
    offset += static_cast<int>(g.mesh.vertices.size());
  }
  return out;
}

absl::Status WriteObjFile(const std::string& path, const ObjModel& model) {
  const std::string text = FormatObj(model);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::PermissionDeniedError(absl::StrCat(path, ": cannot open for writing"));
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}

absl::Status WriteObjFile(const std::string& path, const TriangleMesh& mesh, const std::string& name) {
  ObjModel model;
  model.groups.push_back({name, mesh, {}});
  return WriteObjFile(path, model);
}

}  // namespace e2eaff::geometry
