#include "viz/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "viz/draw.h"

namespace e2eaff::viz {
namespace {

constexpr Rgb kPalette[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},
                            {148, 103, 189}, {140, 86, 75}, {227, 119, 194}, {127, 127, 127}};

// "Nice" step (1, 2, 5 x 10^k) giving about `target` intervals over span.
double NiceStep(double span, int target) {
  const double raw = span / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  const double nice = f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10;
  return nice * mag;
}

std::string TickLabel(double v, double step) {
  if (std::abs(v) < step * 1e-9) v = 0;
  char buf[32];
  const double a = std::abs(v);
  if (a != 0 && (a >= 1e6 || a < 1e-3)) {
    std::snprintf(buf, sizeof(buf), "%.1e", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
    std::snprintf(buf, sizeof(buf), "%.*f", std::min(decimals, 6), v);
  }
  return buf;
}

}  // namespace

absl::StatusOr<Image> RenderLinePlot(const std::vector<LineSeries>& series, const LinePlotOptions& o) {
  if (o.width < 200 || o.height < 150) {
    return absl::InvalidArgumentError(absl::StrCat("plot size ", o.width, "x", o.height, " below 200x150"));
  }
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (size_t s = 0; s < series.size(); ++s) {
    if (series[s].x.size() != series[s].y.size()) {
      return absl::InvalidArgumentError(absl::StrCat("plot series ", s, " ('", series[s].name, "') has ",
                                                     series[s].x.size(), " x and ", series[s].y.size(),
                                                     " y values"));
    }
    const bool band = !series[s].band_low.empty() || !series[s].band_high.empty();
    if (band && (series[s].band_low.size() != series[s].x.size() || series[s].band_high.size() != series[s].x.size())) {
      return absl::InvalidArgumentError(absl::StrCat("plot series ", s, " ('", series[s].name, "') has ",
                                                     series[s].x.size(), " x and a band of ", series[s].band_low.size(),
                                                     " / ", series[s].band_high.size(), " values"));
    }
    for (size_t i = 0; i < series[s].x.size(); ++i) {
      const double x = series[s].x[i], y = series[s].y[i];
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      xmin = std::min(xmin, x);
      xmax = std::max(xmax, x);
      ymin = std::min(ymin, y);
      ymax = std::max(ymax, y);
      if (band && std::isfinite(series[s].band_low[i]) && std::isfinite(series[s].band_high[i])) {
        ymin = std::min(ymin, series[s].band_low[i]);
        ymax = std::max(ymax, series[s].band_high[i]);
      }
    }
  }
  if (!std::isfinite(xmin)) return absl::InvalidArgumentError("plot: no series has a finite point");
  if (o.y_min) ymin = *o.y_min;
  if (o.y_max) ymax = *o.y_max;
  if (!(ymax > ymin)) {
    const double pad = std::max(1e-9, std::abs(ymin) * 0.1 + (ymax == ymin ? 0.5 : 0));
    ymin -= pad;
    ymax += pad;
  }
  if (!(xmax > xmin)) {
    xmin -= 0.5;
    xmax += 0.5;
  }
  Image img(o.width, o.height, kWhite);
  const int left = 70, right = 20, top = o.title.empty() ? 20 : 36, bottom = 50;
  const int pw = o.width - left - right, ph = o.height - top - bottom;
  auto px = [&](double x) { return left + static_cast<int>(std::lround((x - xmin) / (xmax - xmin) * (pw - 1))); };
  auto py = [&](double y) { return top + ph - 1 - static_cast<int>(std::lround((y - ymin) / (ymax - ymin) * (ph - 1))); };
  const Rgb grid{225, 225, 225}, axis{60, 60, 60};
  // Ticks and grid.
  const double xs = NiceStep(xmax - xmin, std::max(2, pw / 90));
  for (double t = std::ceil(xmin / xs) * xs; t <= xmax + xs * 1e-9; t += xs) {
    const int x = px(t);
    DrawLine(&img, x, top, x, top + ph - 1, grid);
    DrawLine(&img, x, top + ph, x, top + ph + 4, axis);
    const std::string l = TickLabel(t, xs);
    DrawText(&img, x - TextWidth(l) / 2, top + ph + 8, l, axis);
  }
  const double ys = NiceStep(ymax - ymin, std::max(2, ph / 60));
  for (double t = std::ceil(ymin / ys) * ys; t <= ymax + ys * 1e-9; t += ys) {
    const int y = py(t);
    DrawLine(&img, left, y, left + pw - 1, y, grid);
    DrawLine(&img, left - 5, y, left - 1, y, axis);
    const std::string l = TickLabel(t, ys);
    DrawText(&img, left - 8 - TextWidth(l), y - 3, l, axis);
  }
  DrawRect(&img, left - 1, top - 1, pw + 2, ph + 2, axis);
  // Series (clipped to the plot area by drawing into a sub-image).
  Image area(pw, ph, kWhite);
  for (int y = 0; y < ph; ++y) {
    for (int x = 0; x < pw; ++x) area.Set(x, y, img.at(left + x, top + y));
  }
  // Bands first, under every line: per pixel column between two points,
  // the interpolated span in a tint of the series' colour.
  const double yclamp_lo = ymin - (ymax - ymin), yclamp_hi = ymax + (ymax - ymin);
  for (size_t s = 0; s < series.size(); ++s) {
    const LineSeries& ls = series[s];
    if (ls.band_low.empty()) continue;
    const Rgb c = ls.color.value_or(kPalette[s % 8]);
    const Rgb tint{static_cast<uint8_t>(c.r / 4 + 191), static_cast<uint8_t>(c.g / 4 + 191),
                   static_cast<uint8_t>(c.b / 4 + 191)};
    for (size_t i = 0; i + 1 < ls.x.size(); ++i) {
      const double x0 = ls.x[i], x1 = ls.x[i + 1];
      const double lo0 = ls.band_low[i], lo1 = ls.band_low[i + 1], hi0 = ls.band_high[i], hi1 = ls.band_high[i + 1];
      if (!std::isfinite(x0) || !std::isfinite(x1) || !std::isfinite(lo0) || !std::isfinite(lo1) ||
          !std::isfinite(hi0) || !std::isfinite(hi1))
        continue;
      const int X0 = px(x0) - left, X1 = px(x1) - left;
      for (int X = std::min(X0, X1); X <= std::max(X0, X1); ++X) {
        const double f = X1 == X0 ? 0.0 : static_cast<double>(X - X0) / (X1 - X0);
        const int ya = py(std::clamp(lo0 + f * (lo1 - lo0), yclamp_lo, yclamp_hi)) - top;
        const int yb = py(std::clamp(hi0 + f * (hi1 - hi0), yclamp_lo, yclamp_hi)) - top;
        for (int Y = std::max(0, std::min(ya, yb)); Y <= std::min(ph - 1, std::max(ya, yb)); ++Y)
          if (X >= 0 && X < pw) area.Set(X, Y, tint);
      }
    }
  }
  for (size_t s = 0; s < series.size(); ++s) {
    const Rgb c = series[s].color.value_or(kPalette[s % 8]);
    bool have = false;
    int lx = 0, ly = 0;
    for (size_t i = 0; i < series[s].x.size(); ++i) {
      const double x = series[s].x[i], y = series[s].y[i];
      if (!std::isfinite(x) || !std::isfinite(y)) {
        have = false;
        continue;
      }
      const int X = px(x) - left, Y = py(std::clamp(y, ymin - (ymax - ymin), ymax + (ymax - ymin))) - top;
      if (have) {
        DrawLine(&area, lx, ly, X, Y, c, o.line_thickness);
      } else if (series[s].x.size() == 1) {
        FillRect(&area, X - 2, Y - 2, 5, 5, c);
      }
      lx = X;
      ly = Y;
      have = true;
    }
  }
  for (int y = 0; y < ph; ++y) {
    for (int x = 0; x < pw; ++x) img.Set(left + x, top + y, area.at(x, y));
  }
  // Labels.
  if (!o.title.empty()) DrawText(&img, o.width / 2 - TextWidth(o.title, 2) / 2, 8, o.title, kBlack, 2);
  if (!o.x_label.empty()) DrawText(&img, left + pw / 2 - TextWidth(o.x_label) / 2, o.height - 16, o.x_label, kBlack);
  if (!o.y_label.empty()) DrawTextVertical(&img, 8, top + ph / 2 + TextWidth(o.y_label) / 2, o.y_label, kBlack);
  // Legend (top-right inside the plot area).
  int lw = 0, n = 0;
  for (const auto& s : series) {
    if (s.name.empty()) continue;
    lw = std::max(lw, TextWidth(s.name));
    ++n;
  }
  if (n > 0) {
    const int bw = lw + 34, bh = n * 14 + 8;
    const int bx = left + pw - bw - 6, by = top + 6;
    FillRect(&img, bx, by, bw, bh, kWhite);
    DrawRect(&img, bx, by, bw, bh, axis);
    int row = 0;
    for (size_t s = 0; s < series.size(); ++s) {
      if (series[s].name.empty()) continue;
      const Rgb c = series[s].color.value_or(kPalette[s % 8]);
      const int y = by + 7 + row * 14;
      DrawLine(&img, bx + 6, y + 3, bx + 22, y + 3, c, 2);
      DrawText(&img, bx + 28, y, series[s].name, kBlack);
      ++row;
    }
  }
  return img;
}

}  // namespace e2eaff::viz
