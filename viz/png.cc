#include "viz/png.h"

#include <cstdlib>
#include <fstream>

#include <zlib.h>

#include "absl/strings/str_cat.h"

namespace e2eaff::viz {
namespace {

void PutU32(std::string* out, uint32_t v) {
  out->push_back(static_cast<char>(v >> 24));
  out->push_back(static_cast<char>(v >> 16));
  out->push_back(static_cast<char>(v >> 8));
  out->push_back(static_cast<char>(v));
}

void Chunk(std::string* out, const char type[4], const std::string& data) {
  PutU32(out, static_cast<uint32_t>(data.size()));
  const size_t start = out->size();
  out->append(type, 4);
  out->append(data);
  const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(out->data() + start),
                          static_cast<uInt>(out->size() - start));
  PutU32(out, static_cast<uint32_t>(crc));
}

uint8_t Paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return static_cast<uint8_t>(a);
  if (pb <= pc) return static_cast<uint8_t>(b);
  return static_cast<uint8_t>(c);
}

}  // namespace

absl::StatusOr<std::string> EncodePng(const std::vector<uint8_t>& pixels, int width, int height,
                                      int channels, int compression_level) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("PNG size ", width, "x", height, " must be positive"));
  }
  if (channels != 3 && channels != 4) {
    return absl::InvalidArgumentError(absl::StrCat("PNG channels ", channels, " must be 3 or 4"));
  }
  const size_t stride = static_cast<size_t>(width) * channels;
  if (pixels.size() != stride * height) {
    return absl::InvalidArgumentError(absl::StrCat("PNG data has ", pixels.size(), " bytes, expected ",
                                                   stride * height));
  }
  // Filtered scanlines: per row, the filter (0 none, 1 sub, 2 up, 4 paeth)
  // with the smallest sum of |signed residual|.
  std::vector<uint8_t> raw((stride + 1) * height);
  std::vector<uint8_t> cand[4];
  for (auto& c : cand) c.resize(stride);
  const uint8_t filters[4] = {0, 1, 2, 4};
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = &pixels[y * stride];
    const uint8_t* up = y > 0 ? &pixels[(y - 1) * stride] : nullptr;
    int best = 0;
    uint64_t best_cost = UINT64_MAX;
    for (int f = 0; f < 4; ++f) {
      uint64_t cost = 0;
      for (size_t i = 0; i < stride; ++i) {
        const int a = i >= static_cast<size_t>(channels) ? row[i - channels] : 0;
        const int b = up ? up[i] : 0;
        const int c = (up && i >= static_cast<size_t>(channels)) ? up[i - channels] : 0;
        int pred = 0;
        switch (filters[f]) {
          case 1: pred = a; break;
          case 2: pred = b; break;
          case 4: pred = Paeth(a, b, c); break;
          default: break;
        }
        const uint8_t r = static_cast<uint8_t>(row[i] - pred);
        cand[f][i] = r;
        cost += static_cast<uint64_t>(std::abs(static_cast<int8_t>(r)));
      }
      if (cost < best_cost) {
        best_cost = cost;
        best = f;
      }
    }
    raw[y * (stride + 1)] = filters[best];
    std::copy(cand[best].begin(), cand[best].end(), raw.begin() + y * (stride + 1) + 1);
  }
  uLongf zsize = compressBound(static_cast<uLong>(raw.size()));
  std::string z(zsize, '\0');
  const int rc = compress2(reinterpret_cast<Bytef*>(&z[0]), &zsize, raw.data(),
                           static_cast<uLong>(raw.size()), compression_level);
  if (rc != Z_OK) return absl::InternalError(absl::StrCat("zlib compress2 failed: ", rc));
  z.resize(zsize);

  std::string out("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  PutU32(&ihdr, static_cast<uint32_t>(width));
  PutU32(&ihdr, static_cast<uint32_t>(height));
  ihdr.push_back(8);                                  // bit depth
  ihdr.push_back(static_cast<char>(channels == 3 ? 2 : 6));  // colour type RGB / RGBA
  ihdr.push_back(0);                                  // deflate
  ihdr.push_back(0);                                  // adaptive filtering
  ihdr.push_back(0);                                  // no interlace
  Chunk(&out, "IHDR", ihdr);
  Chunk(&out, "IDAT", z);
  Chunk(&out, "IEND", "");
  return out;
}

absl::StatusOr<std::string> EncodePng(const Image& image) {
  return EncodePng(image.data(), image.width(), image.height(), 3);
}

namespace {
absl::Status WriteBytes(const std::string& path, const absl::StatusOr<std::string>& bytes) {
  if (!bytes.ok()) return absl::Status(bytes.status().code(), absl::StrCat(path, ": ", bytes.status().message()));
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::PermissionDeniedError(absl::StrCat(path, ": cannot open for writing"));
  out.write(bytes->data(), static_cast<std::streamsize>(bytes->size()));
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}
}  // namespace

absl::Status WritePng(const std::string& path, const Image& image) {
  return WriteBytes(path, EncodePng(image));
}

absl::Status WritePngRgba(const std::string& path, const std::vector<uint8_t>& rgba, int width, int height) {
  return WriteBytes(path, EncodePng(rgba, width, height, 4));
}

}  // namespace e2eaff::viz
