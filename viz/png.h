// PNG encoding (8-bit RGB or RGBA, non-interlaced) with zlib deflate and
// zlib's crc32 (chunks IHDR, one IDAT, IEND). Each row gets the filter
// (none / Sub / Up / Paeth) that minimises the sum of absolute residuals
// (the usual heuristic); output is deterministic for a given input.
// Errors: InvalidArgument for non-positive size, data size mismatch,
// channels not 3 or 4; Internal for a zlib failure; file errors name the path.
// Thread-compatible.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "viz/image.h"

namespace e2eaff::viz {

// `pixels`: height rows of width*channels bytes.
absl::StatusOr<std::string> EncodePng(const std::vector<uint8_t>& pixels, int width, int height,
                                      int channels, int compression_level = 6);
absl::StatusOr<std::string> EncodePng(const Image& image);
absl::Status WritePng(const std::string& path, const Image& image);
absl::Status WritePngRgba(const std::string& path, const std::vector<uint8_t>& rgba, int width,
                          int height);

}  // namespace e2eaff::viz
