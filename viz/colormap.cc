#include "viz/colormap.h"

#include <algorithm>
#include <cmath>

#include "viz/draw.h"

namespace e2eaff::viz {
namespace {

// Viridis sampled at t = 0, 0.125, ..., 1 (sRGB).
constexpr double kViridis[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},
                                   {44, 113, 142}, {33, 144, 141}, {39, 173, 129},
                                   {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};

uint8_t ToByte(double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

Rgb MapColor(ColorMap map, double t) {
  if (std::isnan(t)) return {128, 128, 128};
  t = std::clamp(t, 0.0, 1.0);
  switch (map) {
    case ColorMap::kViridis: {
      const double s = t * 8.0;
      const int i = std::min(7, static_cast<int>(s));
      const double f = s - i;
      return {ToByte(kViridis[i][0] + f * (kViridis[i + 1][0] - kViridis[i][0])),
              ToByte(kViridis[i][1] + f * (kViridis[i + 1][1] - kViridis[i][1])),
              ToByte(kViridis[i][2] + f * (kViridis[i + 1][2] - kViridis[i][2]))};
    }
    case ColorMap::kTurbo: {
      // Polynomial fit of Turbo (A. Mikhailov, 2019), coefficients from the
      // published approximation.
      const double t2 = t * t, t3 = t2 * t, t4 = t3 * t, t5 = t4 * t;
      const double r = 0.13572138 + 4.61539260 * t - 42.66032258 * t2 + 132.13108234 * t3 -
                       152.94239396 * t4 + 59.28637943 * t5;
      const double g = 0.09140261 + 2.19418839 * t + 4.84296658 * t2 - 14.18503333 * t3 +
                       4.27729857 * t4 + 2.82956604 * t5;
      const double b = 0.10667330 + 12.64194608 * t - 60.58204836 * t2 + 110.36276771 * t3 -
                       89.90310912 * t4 + 27.34824973 * t5;
      return {ToByte(255 * std::clamp(r, 0.0, 1.0)), ToByte(255 * std::clamp(g, 0.0, 1.0)),
              ToByte(255 * std::clamp(b, 0.0, 1.0))};
    }
    case ColorMap::kGray:
      return {ToByte(255 * t), ToByte(255 * t), ToByte(255 * t)};
  }
  return {0, 0, 0};
}

void DrawColorBar(Image* image, int x, int y, int w, int h, ColorMap map, const std::string& low_label,
                  const std::string& high_label, Rgb text_color) {
  if (w <= 0 || h <= 1) return;
  for (int j = 0; j < h; ++j) {
    const Rgb c = MapColor(map, 1.0 - static_cast<double>(j) / (h - 1));
    for (int i = 0; i < w; ++i) image->Set(x + i, y + j, c);
  }
  DrawRect(image, x - 1, y - 1, w + 2, h + 2, text_color);
  DrawText(image, x + w + 4, y, high_label, text_color);
  DrawText(image, x + w + 4, y + h - kGlyphHeight + 1, low_label, text_color);
}

}  // namespace e2eaff::viz
