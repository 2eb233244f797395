#include "geometry/ply_io.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace e2eaff::geometry {
namespace {

bool ValidName(const std::string& n) {
  if (n.empty()) return false;
  for (char c : n) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

void AppendFloat(std::string* out, float v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", static_cast<double>(v));
  out->append(buf);
}

void AppendLe(std::string* out, const void* p, size_t n) {
  // Little-endian hosts only write raw bytes; big-endian hosts reverse.
  const auto* b = static_cast<const unsigned char*>(p);
  const uint16_t probe = 1;
  const bool little = *reinterpret_cast<const unsigned char*>(&probe) == 1;
  if (little) {
    out->append(reinterpret_cast<const char*>(b), n);
  } else {
    for (size_t i = n; i-- > 0;) out->push_back(static_cast<char>(b[i]));
  }
}

}  // namespace

absl::StatusOr<std::string> FormatPly(const PlyPointCloud& cloud, PlyFormat format) {
  const size_t n = cloud.points.size();
  if (!cloud.colors.empty() && cloud.colors.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("PLY: ", cloud.colors.size(), " colours for ", n, " points"));
  }
  std::set<std::string> names = {"x", "y", "z", "red", "green", "blue"};
  auto check = [&](const std::string& name, size_t count) -> absl::Status {
    if (!ValidName(name)) {
      return absl::InvalidArgumentError(absl::StrCat("PLY: invalid property name '", name, "'"));
    }
    if (!names.insert(name).second) {
      return absl::InvalidArgumentError(absl::StrCat("PLY: duplicate or reserved property name '", name, "'"));
    }
    if (count != n) {
      return absl::InvalidArgumentError(
          absl::StrCat("PLY: property '", name, "' has ", count, " values for ", n, " points"));
    }
    return absl::OkStatus();
  };
  for (const auto& p : cloud.float_properties) {
    if (absl::Status s = check(p.name, p.values.size()); !s.ok()) return s;
  }
  for (const auto& p : cloud.uchar_properties) {
    if (absl::Status s = check(p.name, p.values.size()); !s.ok()) return s;
  }
  std::string out = "ply\n";
  out += format == PlyFormat::kAscii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n";
  out += "comment e2eaff\n";
  absl::StrAppend(&out, "element vertex ", n, "\n");
  out += "property float x\nproperty float y\nproperty float z\n";
  const bool rgb = !cloud.colors.empty();
  if (rgb) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& p : cloud.float_properties) absl::StrAppend(&out, "property float ", p.name, "\n");
  for (const auto& p : cloud.uchar_properties) absl::StrAppend(&out, "property uchar ", p.name, "\n");
  out += "end_header\n";
  for (size_t i = 0; i < n; ++i) {
    if (format == PlyFormat::kAscii) {
      for (int a = 0; a < 3; ++a) {
        if (a) out.push_back(' ');
        AppendFloat(&out, cloud.points[i][a]);
      }
      if (rgb) {
        for (int a = 0; a < 3; ++a) absl::StrAppend(&out, " ", static_cast<int>(cloud.colors[i][a]));
      }
      for (const auto& p : cloud.float_properties) {
        out.push_back(' ');
        AppendFloat(&out, p.values[i]);
      }
      for (const auto& p : cloud.uchar_properties) absl::StrAppend(&out, " ", static_cast<int>(p.values[i]));
      out.push_back('\n');
    } else {
      for (int a = 0; a < 3; ++a) {
        const float v = cloud.points[i][a];
        AppendLe(&out, &v, 4);
      }
      if (rgb) out.append(reinterpret_cast<const char*>(cloud.colors[i].data()), 3);
      for (const auto& p : cloud.float_properties) AppendLe(&out, &p.values[i], 4);
      for (const auto& p : cloud.uchar_properties) out.push_back(static_cast<char>(p.values[i]));
    }
  }
  return out;
}

absl::Status WritePlyFile(const std::string& path, const PlyPointCloud& cloud, PlyFormat format) {
  absl::StatusOr<std::string> bytes = FormatPly(cloud, format);
  if (!bytes.ok()) return absl::Status(bytes.status().code(), absl::StrCat(path, ": ", bytes.status().message()));
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::PermissionDeniedError(absl::StrCat(path, ": cannot open for writing"));
  out.write(bytes->data(), static_cast<std::streamsize>(bytes->size()));
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}

namespace {

enum class PType { kChar, kUchar, kShort, kUshort, kInt, kUint, kFloat, kDouble };

bool ParseType(absl::string_view t, PType* out, int* size) {
  struct E {
    const char* a;
    const char* b;
    PType t;
    int s;
  };
  static const E table[] = {{"char", "int8", PType::kChar, 1},     {"uchar", "uint8", PType::kUchar, 1},
                            {"short", "int16", PType::kShort, 2},  {"ushort", "uint16", PType::kUshort, 2},
                            {"int", "int32", PType::kInt, 4},      {"uint", "uint32", PType::kUint, 4},
                            {"float", "float32", PType::kFloat, 4}, {"double", "float64", PType::kDouble, 8}};
  for (const E& e : table) {
    if (t == e.a || t == e.b) {
      *out = e.t;
      *size = e.s;
      return true;
    }
  }
  return false;
}

double ReadLe(const unsigned char* p, PType t) {
  unsigned char b[8];
  int s = 1;
  switch (t) {
    case PType::kChar: case PType::kUchar: s = 1; break;
    case PType::kShort: case PType::kUshort: s = 2; break;
    case PType::kInt: case PType::kUint: case PType::kFloat: s = 4; break;
    case PType::kDouble: s = 8; break;
  }
  const uint16_t probe = 1;
  const bool little = *reinterpret_cast<const unsigned char*>(&probe) == 1;
  for (int i = 0; i < s; ++i) b[i] = little ? p[i] : p[s - 1 - i];
  switch (t) {
    case PType::kChar: { int8_t v; std::memcpy(&v, b, 1); return v; }
    case PType::kUchar: return b[0];
    case PType::kShort: { int16_t v; std::memcpy(&v, b, 2); return v; }
    case PType::kUshort: { uint16_t v; std::memcpy(&v, b, 2); return v; }
    case PType::kInt: { int32_t v; std::memcpy(&v, b, 4); return v; }
    case PType::kUint: { uint32_t v; std::memcpy(&v, b, 4); return v; }
    case PType::kFloat: { float v; std::memcpy(&v, b, 4); return v; }
    case PType::kDouble: { double v; std::memcpy(&v, b, 8); return v; }
  }
  return 0;
}

// Values must be finite and fit their declared type (and a float when stored
// as one), so the conversions below are defined.
absl::Status CheckRange(double v, PType t) {
  if (!std::isfinite(v)) return absl::InvalidArgumentError("value is not finite");
  double lo = -3.4e38, hi = 3.4e38;
  switch (t) {
    case PType::kChar: lo = -128; hi = 127; break;
    case PType::kUchar: lo = 0; hi = 255; break;
    case PType::kShort: lo = -32768; hi = 32767; break;
    case PType::kUshort: lo = 0; hi = 65535; break;
    case PType::kInt: lo = -2147483648.0; hi = 2147483647.0; break;
    case PType::kUint: lo = 0; hi = 4294967295.0; break;
    default: break;
  }
  if (v < lo || v > hi) return absl::InvalidArgumentError(absl::StrCat("value ", v, " outside [", lo, ", ", hi, "]"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<PlyPointCloud> ParsePly(const std::string& bytes, const std::string& src) {
  auto err = [&](int line, absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat(src, ":", line, ": ", what));
  };
  size_t pos = 0;
  int line = 0;
  bool binary = false, have_format = false, in_vertex = false, seen_vertex = false;
  int64_t num_vertices = -1;
  struct Prop {
    std::string name;
    PType type;
    int size;
  };
  std::vector<Prop> props;
  for (;;) {
    const size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) return err(line + 1, "header without end_header");
    ++line;
    absl::string_view l(bytes.data() + pos, eol - pos);
    pos = eol + 1;
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    l = absl::StripAsciiWhitespace(l);
    if (line == 1) {
      if (l != "ply") return err(1, "not a PLY file (first line is not 'ply')");
      continue;
    }
    const std::vector<absl::string_view> tok = absl::StrSplit(l, ' ', absl::SkipEmpty());
    if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "end_header") break;
    if (tok[0] == "format") {
      if (tok.size() != 3) return err(line, "bad format line");
      if (tok[1] == "ascii") binary = false;
      else if (tok[1] == "binary_little_endian") binary = true;
      else return err(line, absl::StrCat("unsupported format '", tok[1], "'"));
      have_format = true;
    } else if (tok[0] == "element") {
      if (tok.size() != 3) return err(line, "bad element line");
      in_vertex = tok[1] == "vertex";
      if (in_vertex) {
        if (seen_vertex) return err(line, "second vertex element");
        if (!absl::SimpleAtoi(tok[2], &num_vertices) || num_vertices < 0) {
          return err(line, absl::StrCat("bad vertex count '", tok[2], "'"));
        }
        seen_vertex = true;
      } else if (!seen_vertex) {
        return err(line, absl::StrCat("element '", tok[1], "' before the vertex element is not supported"));
      }
    } else if (tok[0] == "property") {
      if (!in_vertex) continue;  // properties of later elements are ignored.
      if (tok.size() != 3) return err(line, "vertex property must be a scalar 'property TYPE NAME'");
      Prop p;
      if (!ParseType(tok[1], &p.type, &p.size)) return err(line, absl::StrCat("unknown type '", tok[1], "'"));
      p.name = std::string(tok[2]);
      props.push_back(p);
    } else {
      return err(line, absl::StrCat("unknown header keyword '", tok[0], "'"));
    }
  }
  if (!have_format) return err(line, "no format line");
  if (!seen_vertex) return err(line, "no vertex element");
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1;
  for (size_t i = 0; i < props.size(); ++i) {
    const std::string& n = props[i].name;
    int* slot = n == "x" ? &ix : n == "y" ? &iy : n == "z" ? &iz : n == "red" ? &ir : n == "green" ? &ig
              : n == "blue" ? &ib : nullptr;
    if (slot) *slot = static_cast<int>(i);
  }
  if (ix < 0 || iy < 0 || iz < 0) return err(line, "vertex element lacks x, y or z");
  // Colours are uchar red/green/blue; other types are ordinary properties
  // (a float "red" of 300 must not be narrowed to a byte).
  const bool rgb = ir >= 0 && ig >= 0 && ib >= 0 && props[ir].type == PType::kUchar &&
                   props[ig].type == PType::kUchar && props[ib].type == PType::kUchar;
  PlyPointCloud cloud;
  std::vector<int> slot(props.size(), -1);  // index into float/uchar property arrays
  std::vector<int> kind(props.size(), 0);   // 0 xyz/rgb, 1 float, 2 uchar
  for (size_t i = 0; i < props.size(); ++i) {
    const int ii = static_cast<int>(i);
    if (ii == ix || ii == iy || ii == iz || (rgb && (ii == ir || ii == ig || ii == ib))) continue;
    if (props[i].type == PType::kUchar) {
      kind[i] = 2;
      slot[i] = static_cast<int>(cloud.uchar_properties.size());
      cloud.uchar_properties.push_back({props[i].name, {}});
    } else {
      kind[i] = 1;
      slot[i] = static_cast<int>(cloud.float_properties.size());
      cloud.float_properties.push_back({props[i].name, {}});
    }
  }
  size_t record = 0;
  for (const Prop& p : props) record += p.size;
  // Division, not num_vertices * record, which wraps for a forged count.
  if (binary && static_cast<uint64_t>(num_vertices) > (bytes.size() - pos) / record) {
    return absl::InvalidArgumentError(absl::StrCat(src, ": binary body holds fewer than ", num_vertices,
                                                   " vertices of ", record, " bytes"));
  }
  std::vector<double> vals(props.size());
  // Bounded by the bytes present (an ASCII vertex takes at least 2 bytes per
  // property), so a forged count cannot trigger a huge allocation.
  const uint64_t min_record = binary ? std::max<size_t>(record, 1) : 2 * props.size();
  const size_t reserve = static_cast<size_t>(
      std::min<uint64_t>(static_cast<uint64_t>(num_vertices), (bytes.size() - pos) / min_record + 1));
  cloud.points.reserve(reserve);
  int ascii_line = line;
  for (int64_t v = 0; v < num_vertices; ++v) {
    if (binary) {
      const auto* p = reinterpret_cast<const unsigned char*>(bytes.data() + pos);
      size_t off = 0;
      for (size_t i = 0; i < props.size(); ++i) {
        vals[i] = ReadLe(p + off, props[i].type);
        off += props[i].size;
        if (absl::Status st = CheckRange(vals[i], props[i].type); !st.ok()) {
          return absl::InvalidArgumentError(absl::StrCat(src, ": vertex ", v, " property '", props[i].name,
                                                         "': ", st.message()));
        }
      }
      pos += record;
    } else {
      const size_t eol = bytes.find('\n', pos);
      absl::string_view l(bytes.data() + pos, (eol == std::string::npos ? bytes.size() : eol) - pos);
      ++ascii_line;
      if (eol == std::string::npos && l.empty()) {
        return absl::InvalidArgumentError(absl::StrCat(src, ": file ends after ", v, " of ", num_vertices, " vertices"));
      }
      pos = eol == std::string::npos ? bytes.size() : eol + 1;
      const std::vector<absl::string_view> tok = absl::StrSplit(absl::StripAsciiWhitespace(l), absl::ByAnyChar(" \t"), absl::SkipEmpty());
      if (tok.size() != props.size()) {
        return err(ascii_line, absl::StrCat("vertex ", v, " has ", tok.size(), " values, expected ", props.size()));
      }
      for (size_t i = 0; i < props.size(); ++i) {
        if (!absl::SimpleAtod(tok[i], &vals[i])) {
          return err(ascii_line, absl::StrCat("vertex ", v, ": cannot parse '", tok[i], "'"));
        }
        if (absl::Status st = CheckRange(vals[i], props[i].type); !st.ok()) {
          return err(ascii_line, absl::StrCat("vertex ", v, " property '", props[i].name, "': ", st.message()));
        }
      }
    }
    cloud.points.emplace_back(static_cast<float>(vals[ix]), static_cast<float>(vals[iy]), static_cast<float>(vals[iz]));
    if (rgb) {
      cloud.colors.push_back({static_cast<uint8_t>(vals[ir]), static_cast<uint8_t>(vals[ig]),
                              static_cast<uint8_t>(vals[ib])});
    }
    for (size_t i = 0; i < props.size(); ++i) {
      if (kind[i] == 1) cloud.float_properties[slot[i]].values.push_back(static_cast<float>(vals[i]));
      if (kind[i] == 2) cloud.uchar_properties[slot[i]].values.push_back(static_cast<uint8_t>(vals[i]));
    }
  }
  return cloud;
}

absl::StatusOr<PlyPointCloud> ReadPlyFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open PLY file"));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParsePly(ss.str(), path);
}

}  // namespace e2eaff::geometry
