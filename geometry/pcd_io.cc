#include "geometry/pcd_io.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace e2eaff::geometry {
namespace {

constexpr int64_t kMaxPoints = 100'000'000;

struct Field {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  int64_t offset = 0;  // bytes into a binary record
};

absl::Status Bad(const std::string& src, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(src, ": ", what));
}

// Reads the value at `p` of a field of the given type and size as a double.
double ReadBinary(const char* p, char type, int size) {
  auto as = [p](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return static_cast<double>(v);
  };
  if (type == 'F') return size == 4 ? as(float{}) : as(double{});
  if (type == 'I') {
    switch (size) {
      case 1: return as(int8_t{});
      case 2: return as(int16_t{});
      case 4: return as(int32_t{});
      default: return as(int64_t{});
    }
  }
  switch (size) {
    case 1: return as(uint8_t{});
    case 2: return as(uint16_t{});
    case 4: return as(uint32_t{});
    default: return as(uint64_t{});
  }
}

}  // namespace

absl::StatusOr<PcdCloud> ParsePcd(std::string_view bytes_in, std::string_view source_name) {
  const absl::string_view bytes(bytes_in.data(), bytes_in.size());
  const std::string src(source_name);
  std::vector<Field> fields;
  int64_t width = -1, height = -1, points = -1;
  std::string data;
  size_t pos = 0;
  int line_no = 0;
  bool have_size = false, have_type = false;
  while (data.empty()) {
    if (pos >= bytes.size()) return Bad(src, "the header ends without a DATA line");
    const size_t eol = bytes.find('\n', pos);
    const absl::string_view raw = bytes.substr(pos, eol == absl::string_view::npos ? bytes.size() - pos : eol - pos);
    pos = eol == absl::string_view::npos ? bytes.size() : eol + 1;
    ++line_no;
    const absl::string_view line = absl::StripAsciiWhitespace(raw);
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> tok = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const std::string& key = tok[0];
    const size_t n = tok.size() - 1;
    auto at = [&](const std::string& what) { return absl::StrCat("header line ", line_no, " (", key, "): ", what); };
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS") {
      if (n == 0) return Bad(src, at("no field names"));
      for (size_t i = 1; i < tok.size(); ++i) fields.push_back(Field{tok[i]});
    } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
      if (n != fields.size()) {
        return Bad(src, at(absl::StrCat(n, " values for ", fields.size(), " FIELDS")));
      }
      for (size_t i = 0; i < n; ++i) {
        const std::string& v = tok[i + 1];
        if (key == "TYPE") {
          if (v.size() != 1 || (v[0] != 'F' && v[0] != 'I' && v[0] != 'U')) return Bad(src, at("type '" + v + "' is not F, I or U"));
          fields[i].type = v[0];
          have_type = true;
        } else {
          int x = 0;
          if (!absl::SimpleAtoi(v, &x)) return Bad(src, at("'" + v + "' is not an integer"));
          if (key == "SIZE") {
            if (x != 1 && x != 2 && x != 4 && x != 8) return Bad(src, at("size " + v + " is not 1, 2, 4 or 8"));
            fields[i].size = x;
            have_size = true;
          } else {
            if (x < 1 || x > 1 << 20) return Bad(src, at("count " + v + " is out of range"));
            fields[i].count = x;
          }
        }
      }
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      int64_t x = 0;
      if (n != 1 || !absl::SimpleAtoi(tok[1], &x) || x < 0 || x > kMaxPoints) {
        return Bad(src, at(absl::StrCat("expected one count in [0, ", kMaxPoints, "]")));
      }
      (key == "WIDTH" ? width : key == "HEIGHT" ? height : points) = x;
    } else if (key == "DATA") {
      if (n != 1) return Bad(src, at("expected ascii or binary"));
      data = tok[1];
      if (data == "binary_compressed") {
        return Bad(src, "DATA binary_compressed is not supported; convert the file to binary or ascii "
                        "(PCL: pcl_convert_pcd_ascii_binary IN OUT 1)");
      }
      if (data != "ascii" && data != "binary") return Bad(src, at("'" + data + "' is not ascii or binary"));
    } else {
      return Bad(src, at("unknown header keyword (is this a PCD file?)"));
    }
  }
  if (fields.empty()) return Bad(src, "no FIELDS line");
  if (!have_size || !have_type) return Bad(src, "the header needs SIZE and TYPE lines");
  // (Found by the pcd_reader fuzzer: TYPE F with SIZE 2 read 8 bytes.)
  for (const Field& f : fields) {
    if (f.type == 'F' && f.size != 4 && f.size != 8) {
      return Bad(src, absl::StrCat("field ", f.name, ": TYPE F needs SIZE 4 or 8, not ", f.size));
    }
  }
  if (width < 0 || height < 0) return Bad(src, "the header needs WIDTH and HEIGHT lines");
  if (width * height > kMaxPoints) return Bad(src, "WIDTH x HEIGHT is too large");
  if (points >= 0 && points != width * height) {
    return Bad(src, absl::StrCat("POINTS ", points, " differs from WIDTH x HEIGHT = ", width * height));
  }
  const int64_t count = width * height;
  int xyz[3] = {-1, -1, -1};       // value index within an ascii line
  const Field* xyz_field[3] = {nullptr, nullptr, nullptr};
  int64_t record = 0;
  int values_per_point = 0;
  for (size_t i = 0; i < fields.size(); ++i) {
    fields[i].offset = record;
    record += static_cast<int64_t>(fields[i].size) * fields[i].count;
    for (int k = 0; k < 3; ++k) {
      if (fields[i].name == std::string(1, static_cast<char>('x' + k))) {
        if (fields[i].type != 'F' || fields[i].count != 1) {
          return Bad(src, absl::StrCat("field ", fields[i].name, " must be TYPE F with COUNT 1"));
        }
        xyz[k] = static_cast<int>(values_per_point);
        xyz_field[k] = &fields[i];
      }
    }
    values_per_point += fields[i].count;
  }
  if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) return Bad(src, "the cloud needs fields x, y and z");
  if (record > (int64_t{1} << 24)) return Bad(src, absl::StrCat("a point record of ", record, " bytes is too large"));

  PcdCloud out;
  out.width = width;
  out.height = height;
  out.points.reserve(static_cast<size_t>(count));
  auto keep = [&out](double x, double y, double z) {
    if (std::isfinite(x) && std::isfinite(y) && std::isfinite(z) && std::fabs(x) < 3e38 && std::fabs(y) < 3e38 &&
        std::fabs(z) < 3e38) {
      out.points.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    } else {
      ++out.dropped_nonfinite;
    }
  };
  if (data == "binary") {
    if (static_cast<int64_t>(bytes.size() - pos) / record < count) {
      return Bad(src, absl::StrCat("binary data holds ", bytes.size() - pos, " bytes, ", count, " points of ", record,
                                   " bytes need ", count * record));
    }
    const char* base = bytes.data() + pos;
    for (int64_t i = 0; i < count; ++i) {
      const char* r = base + i * record;
      keep(ReadBinary(r + xyz_field[0]->offset, 'F', xyz_field[0]->size),
           ReadBinary(r + xyz_field[1]->offset, 'F', xyz_field[1]->size),
           ReadBinary(r + xyz_field[2]->offset, 'F', xyz_field[2]->size));
    }
    return out;
  }
  // ascii: one point per line, values_per_point numbers ("nan" allowed).
  int64_t read = 0;
  while (read < count && pos < bytes.size()) {
    const size_t eol = bytes.find('\n', pos);
    const absl::string_view raw = bytes.substr(pos, eol == absl::string_view::npos ? bytes.size() - pos : eol - pos);
    pos = eol == absl::string_view::npos ? bytes.size() : eol + 1;
    ++line_no;
    const absl::string_view line = absl::StripAsciiWhitespace(raw);
    if (line.empty()) continue;
    std::vector<absl::string_view> tok = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (static_cast<int>(tok.size()) != values_per_point) {
      return Bad(src, absl::StrCat("line ", line_no, " (point ", read, "): ", tok.size(), " values, expected ",
                                   values_per_point));
    }
    double v[3];
    for (int k = 0; k < 3; ++k) {
      const std::string s(tok[static_cast<size_t>(xyz[k])]);
      if (s == "nan" || s == "NaN" || s == "-nan") {
        v[k] = std::nan("");
      } else if (!absl::SimpleAtod(s, &v[k])) {
        return Bad(src, absl::StrCat("line ", line_no, " (point ", read, "): '", s.substr(0, 32), "' is not a number"));
      }
    }
    keep(v[0], v[1], v[2]);
    ++read;
  }
  if (read < count) return Bad(src, absl::StrCat("the data ends after ", read, " of ", count, " points"));
  return out;
}

absl::StatusOr<PcdCloud> ReadPcdFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read '", path, "'"));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParsePcd(ss.str(), path);
}

}  // namespace e2eaff::geometry
