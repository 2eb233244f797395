// Line plots rendered to an Image (for training curves: `e2eaffctl plot`).
//
// Contract: each series is drawn as a polyline through its (x, y) points
// (non-finite points break the line), over its band when it has one (a
// tint of its colour between band_low and band_high at each x, e.g. the
// spread over seeds); axes span the data range, bands included (or the given
// limits) with "nice" ticks (1, 2, 5 x 10^k), tick labels, axis labels, a
// title and a legend box listing the series names with their colours.
// Errors: InvalidArgument for no series with a finite point, x/y (or band)
// size mismatch, or a size smaller than 200x150.
// Thread-compatible.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "viz/image.h"

namespace e2eaff::viz {

struct LineSeries {
  std::string name;
  std::vector<double> x, y;
  std::optional<Rgb> color;  // default: a fixed palette by series index.
  std::vector<double> band_low, band_high;  // empty, or one per x
};

struct LinePlotOptions {
  int width = 800;
  int height = 500;
  std::string title;
  std::string x_label;
  std::string y_label;
  std::optional<double> y_min, y_max;  // default: data range.
  int line_thickness = 2;
};

absl::StatusOr<Image> RenderLinePlot(const std::vector<LineSeries>& series,
                                     const LinePlotOptions& options = {});

}  // namespace e2eaff::viz
