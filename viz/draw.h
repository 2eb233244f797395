// 2-D drawing into an Image: lines, rectangles, and text in a built-in 5x7
// bitmap font. All primitives clip to the image.
// Font: digits, A-Z (lower case drawn as upper case), space and
// . , - + % : / ( ) = _ [ ] < > ' ! ? * #; unknown characters draw as a box.
// Each glyph cell is 6x8 pixels times `scale` (1 column / row of spacing).
// Thread-compatible (the image is the only state).
#pragma once

#include <string_view>

#include "viz/image.h"

namespace e2eaff::viz {

inline constexpr int kGlyphAdvance = 6;  // pixels at scale 1
inline constexpr int kGlyphHeight = 8;

void DrawLine(Image* image, int x0, int y0, int x1, int y1, Rgb color, int thickness = 1);
void FillRect(Image* image, int x, int y, int w, int h, Rgb color);
void DrawRect(Image* image, int x, int y, int w, int h, Rgb color);
// (x, y) is the top-left of the first glyph. '\n' starts a new line.
void DrawText(Image* image, int x, int y, std::string_view text, Rgb color, int scale = 1);
int TextWidth(std::string_view text, int scale = 1);
// Text rotated 90 degrees counter-clockwise (reading bottom to top), (x, y) is
// the bottom-left of the first glyph; for y-axis labels.
void DrawTextVertical(Image* image, int x, int y, std::string_view text, Rgb color, int scale = 1);

}  // namespace e2eaff::viz
