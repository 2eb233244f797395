// An 8-bit RGB image in row-major order, origin at the top-left pixel,
// x to the right, y down.
//
// Contract: width, height >= 0; pixel (x, y) is at data()[3 * (y * width + x)].
// Set() ignores out-of-range pixels (drawing code relies on clipping there);
// at() does not check. Plain value type, thread-compatible.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace e2eaff::viz {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
  bool operator!=(const Rgb& o) const { return !(*this == o); }
};

inline constexpr Rgb kBlack{0, 0, 0};
inline constexpr Rgb kWhite{255, 255, 255};

class Image {
 public:
  Image() = default;
  Image(int width, int height, Rgb fill = kBlack);

  int width() const { return width_; }
  int height() const { return height_; }
  bool InBounds(int x, int y) const { return x >= 0 && y >= 0 && x < width_ && y < height_; }
  Rgb at(int x, int y) const {
    const uint8_t* p = &data_[3 * (static_cast<size_t>(y) * width_ + x)];
    return {p[0], p[1], p[2]};
  }
  void Set(int x, int y, Rgb c) {
    if (!InBounds(x, y)) return;
    uint8_t* p = &data_[3 * (static_cast<size_t>(y) * width_ + x)];
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  }
  // Alpha-blends c over the pixel (alpha in [0,1]).
  void Blend(int x, int y, Rgb c, float alpha);
  void Fill(Rgb c);
  const std::vector<uint8_t>& data() const { return data_; }
  std::vector<uint8_t>& data() { return data_; }

 private:
  int width_ = 0, height_ = 0;
  std::vector<uint8_t> data_;
};

}  // namespace e2eaff::viz
