// Colour maps for scalar values in [0, 1] (values are clamped; NaN maps to
// grey) and a colour-scale bar drawn into an image.
//   kViridis: perceptually uniform dark-blue -> green -> yellow (piecewise
//             linear through sampled viridis anchor colours).
//   kTurbo:   rainbow blue -> cyan -> green -> yellow -> red for affordance
//             (polynomial approximation of Google's Turbo).
// Thread-safe (pure functions).
#pragma once

#include <string>

#include "viz/image.h"

namespace e2eaff::viz {

enum class ColorMap { kViridis, kTurbo, kGray };

Rgb MapColor(ColorMap map, double t);
inline Rgb Viridis(double t) { return MapColor(ColorMap::kViridis, t); }
inline Rgb Turbo(double t) { return MapColor(ColorMap::kTurbo, t); }

// Vertical bar at (x, y) of w x h pixels, value 1 at the top, with a black
// frame and the two labels (e.g. "0" and "1") written to its right.
void DrawColorBar(Image* image, int x, int y, int w, int h, ColorMap map,
                  const std::string& low_label, const std::string& high_label,
                  Rgb text_color = kBlack);

}  // namespace e2eaff::viz
