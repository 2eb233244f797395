#include "viz/image.h"

#include <algorithm>
#include <cmath>

namespace e2eaff::viz {

Image::Image(int width, int height, Rgb fill)
    : width_(std::max(0, width)), height_(std::max(0, height)),
      data_(3 * static_cast<size_t>(width_) * height_) {
  Fill(fill);
}

void Image::Fill(Rgb c) {
  for (size_t i = 0; i + 2 < data_.size(); i += 3) {
    data_[i] = c.r;
    data_[i + 1] = c.g;
    data_[i + 2] = c.b;
  }
}

void Image::Blend(int x, int y, Rgb c, float alpha) {
  if (!InBounds(x, y)) return;
  alpha = std::clamp(alpha, 0.0f, 1.0f);
  uint8_t* p = &data_[3 * (static_cast<size_t>(y) * width_ + x)];
  const uint8_t src[3] = {c.r, c.g, c.b};
  for (int i = 0; i < 3; ++i) {
    p[i] = static_cast<uint8_t>(std::lround(p[i] * (1.0f - alpha) + src[i] * alpha));
  }
}

}  // namespace e2eaff::viz
