#include <cstring>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <zlib.h>

#include "geometry/mesh.h"
#include "viz/camera.h"
#include "viz/cloud_picture.h"
#include "viz/colormap.h"
#include "viz/draw.h"
#include "viz/image.h"
#include "viz/plot.h"
#include "viz/png.h"
#include "viz/render.h"

namespace e2eaff::viz {
namespace {

uint32_t U32(const std::string& s, size_t at) {
  return (uint32_t(uint8_t(s[at])) << 24) | (uint32_t(uint8_t(s[at + 1])) << 16) |
         (uint32_t(uint8_t(s[at + 2])) << 8) | uint32_t(uint8_t(s[at + 3]));
}

// Minimal PNG decoder for the test: checks signature, chunk CRCs and IHDR,
// inflates the IDAT stream and undoes the filters.
std::vector<uint8_t> DecodePng(const std::string& png, int* w, int* h, int* channels) {
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  size_t pos = 8;
  std::string idat;
  bool seen_end = false;
  while (pos + 12 <= png.size()) {
    const uint32_t len = U32(png, pos);
    const std::string type = png.substr(pos + 4, 4);
    const std::string data = png.substr(pos + 8, len);
    const uint32_t crc = U32(png, pos + 8 + len);
    EXPECT_EQ(crc, crc32(0, reinterpret_cast<const Bytef*>(png.data() + pos + 4), len + 4)) << type;
    if (type == "IHDR") {
      EXPECT_EQ(len, 13u);
      *w = static_cast<int>(U32(data, 0));
      *h = static_cast<int>(U32(data, 4));
      EXPECT_EQ(data[8], 8);
      *channels = data[9] == 2 ? 3 : data[9] == 6 ? 4 : 0;
      EXPECT_EQ(data[10], 0);
      EXPECT_EQ(data[11], 0);
      EXPECT_EQ(data[12], 0);
    } else if (type == "IDAT") {
      idat += data;
    } else if (type == "IEND") {
      seen_end = true;
    }
    pos += 12 + len;
  }
  EXPECT_TRUE(seen_end);
  EXPECT_EQ(pos, png.size());
  const size_t stride = static_cast<size_t>(*w) * *channels;
  std::vector<uint8_t> raw((stride + 1) * *h);
  uLongf raw_len = raw.size();
  EXPECT_EQ(uncompress(raw.data(), &raw_len, reinterpret_cast<const Bytef*>(idat.data()), idat.size()), Z_OK);
  EXPECT_EQ(raw_len, raw.size());
  std::vector<uint8_t> out(stride * *h);
  for (int y = 0; y < *h; ++y) {
    const uint8_t f = raw[y * (stride + 1)];
    const uint8_t* in = &raw[y * (stride + 1) + 1];
    uint8_t* row = &out[y * stride];
    const uint8_t* up = y ? &out[(y - 1) * stride] : nullptr;
    for (size_t i = 0; i < stride; ++i) {
      const int a = i >= size_t(*channels) ? row[i - *channels] : 0;
      const int b = up ? up[i] : 0;
      const int c = (up && i >= size_t(*channels)) ? up[i - *channels] : 0;
      int pred = 0;
      if (f == 1) pred = a;
      if (f == 2) pred = b;
      if (f == 3) pred = (a + b) / 2;
      if (f == 4) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        pred = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
      }
      EXPECT_LE(f, 4);
      row[i] = static_cast<uint8_t>(in[i] + pred);
    }
  }
  return out;
}

TEST(PngTest, RgbRoundTripsThroughDecoder) {
  Image img(37, 23, Rgb{10, 20, 30});
  for (int y = 0; y < 23; ++y) {
    for (int x = 0; x < 37; ++x) img.Set(x, y, Rgb{uint8_t(x * 7), uint8_t(y * 11), uint8_t((x * y) & 255)});
  }
  const std::string path = ::testing::TempDir() + "/viz_test.png";
  ASSERT_TRUE(WritePng(path, img).ok());
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  int w = 0, h = 0, c = 0;
  const std::vector<uint8_t> px = DecodePng(ss.str(), &w, &h, &c);
  EXPECT_EQ(w, 37);
  EXPECT_EQ(h, 23);
  EXPECT_EQ(c, 3);
  EXPECT_EQ(px, img.data());
  EXPECT_EQ(*EncodePng(img), ss.str());  // deterministic
}

TEST(PngTest, RgbaAndErrors) {
  std::vector<uint8_t> rgba(4 * 5 * 3);
  for (size_t i = 0; i < rgba.size(); ++i) rgba[i] = static_cast<uint8_t>(i * 13);
  absl::StatusOr<std::string> png = EncodePng(rgba, 5, 3, 4);
  ASSERT_TRUE(png.ok());
  int w, h, c;
  EXPECT_EQ(DecodePng(*png, &w, &h, &c), rgba);
  EXPECT_EQ(c, 4);
  EXPECT_FALSE(EncodePng(rgba, 5, 4, 4).ok());
  EXPECT_FALSE(EncodePng(rgba, 0, 3, 4).ok());
  EXPECT_FALSE(EncodePng(rgba, 5, 3, 2).ok());
  EXPECT_FALSE(WritePng("/nonexistent/dir/a.png", Image(2, 2)).ok());
}

TEST(CameraTest, LookAtProjection) {
  absl::StatusOr<PinholeCamera> cam =
      PinholeCamera::LookAt(Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), 0.9, 640, 480);
  ASSERT_TRUE(cam.ok());
  Eigen::Vector2d px;
  double depth;
  ASSERT_TRUE(cam->Project(Eigen::Vector3d(0, 0, 0), &px, &depth));
  EXPECT_NEAR(px.x(), 320, 1e-9);
  EXPECT_NEAR(px.y(), 240, 1e-9);
  EXPECT_NEAR(depth, 2, 1e-12);
  ASSERT_TRUE(cam->Project(Eigen::Vector3d(0, 0, 0.5), &px, &depth));
  EXPECT_LT(px.y(), 240);  // world up is image up
  ASSERT_TRUE(cam->Project(Eigen::Vector3d(0, 0.5, 0), &px, &depth));
  EXPECT_GT(px.x(), 320);  // looking along -x with z up: world +y is image right
  EXPECT_NEAR(px.x() - 320, cam->focal_px() * 0.5 / 2, 1e-9);
  EXPECT_FALSE(cam->Project(Eigen::Vector3d(3, 0, 0), &px, &depth));  // behind
  EXPECT_FALSE(PinholeCamera::LookAt(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), 0.9, 64, 48).ok());
  EXPECT_FALSE(PinholeCamera::LookAt(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 0, 1), 0.9, 64, 48).ok());
  EXPECT_FALSE(PinholeCamera::LookAt(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), 4.0, 64, 48).ok());
}

TEST(RenderTest, MeshAndPointsWithDepthTest) {
  absl::StatusOr<PinholeCamera> cam =
      PinholeCamera::LookAt(Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), 0.8, 160, 120);
  ASSERT_TRUE(cam.ok());
  Renderer r(*cam, kWhite);
  const Rgb red{200, 0, 0};
  r.DrawMesh(geometry::MakeBoxMesh(Eigen::Vector3d(0.3, 0.3, 0.3)), red);
  const Rgb centre = r.image().at(80, 60);
  EXPECT_GT(centre.r, 100);
  EXPECT_EQ(centre.g, 0);
  EXPECT_EQ(r.image().at(2, 2), kWhite);
  EXPECT_NEAR(r.depth()[60 * 160 + 80], 2.7, 1e-3);  // front face at x = 0.3
  // A point behind the box is hidden; one in front is drawn, in either order.
  const Rgb blue{0, 0, 255}, green{0, 255, 0};
  r.DrawPoints({Eigen::Vector3f(-1, 0, 0)}, {blue}, 2);
  EXPECT_NE(r.image().at(80, 60), blue);
  r.DrawPoints({Eigen::Vector3f(1, 0, 0)}, {green}, 2);
  EXPECT_EQ(r.image().at(80, 60), green);
  EXPECT_EQ(r.image().at(82, 62), green);  // splat radius 2
  EXPECT_NE(r.image().at(84, 60), green);
  r.DrawPoints({Eigen::Vector3f(1.5f, 0, 0)}, {}, 0, blue);
  EXPECT_EQ(r.image().at(80, 60), blue);
  r.DrawPoints({Eigen::Vector3f(1.2f, 0, 0)}, {}, 0, red);
  EXPECT_EQ(r.image().at(80, 60), blue);
  r.DrawSegment(Eigen::Vector3d(2, 0, -0.5), Eigen::Vector3d(2, 0, 0.5), kBlack, 1);
  int black = 0;
  for (int y = 0; y < 120; ++y) black += r.image().at(80, y) == kBlack || r.image().at(79, y) == kBlack;
  EXPECT_GT(black, 30);
  r.Clear();
  EXPECT_EQ(r.image().at(80, 60), kWhite);
}

TEST(ColorMapTest, EndpointsAndClamping) {
  EXPECT_EQ(Viridis(0), (Rgb{68, 1, 84}));
  EXPECT_EQ(Viridis(1), (Rgb{253, 231, 37}));
  EXPECT_EQ(Viridis(-3), Viridis(0));
  EXPECT_EQ(Viridis(7), Viridis(1));
  const Rgb lo = Turbo(0.1), mid = Turbo(0.5), hi = Turbo(1.0);
  EXPECT_GT(lo.b, lo.r);
  EXPECT_GT(hi.r, hi.b);
  EXPECT_GT(mid.g, 150);
  EXPECT_EQ(MapColor(ColorMap::kTurbo, NAN), (Rgb{128, 128, 128}));
  // Viridis luminance increases monotonically.
  double prev = -1;
  for (int i = 0; i <= 100; ++i) {
    const Rgb c = Viridis(i / 100.0);
    const double lum = 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
    EXPECT_GT(lum, prev - 0.5);
    prev = lum;
  }
  Image img(60, 120, kWhite);
  DrawColorBar(&img, 5, 5, 10, 100, ColorMap::kTurbo, "0", "1");
  EXPECT_EQ(img.at(8, 5), Turbo(1.0));
  EXPECT_EQ(img.at(8, 104), Turbo(0.0));
}

TEST(DrawTest, TextLinesAndRects) {
  Image img(100, 30, kWhite);
  DrawText(&img, 1, 1, "1", kBlack);
  int ink = 0;
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 100; ++x) ink += img.at(x, y) == kBlack;
  }
  EXPECT_EQ(ink, 10);  // the '1' glyph has 10 pixels set
  EXPECT_EQ(TextWidth("abc"), 17);
  EXPECT_EQ(TextWidth("ab", 2), 22);
  Image a(100, 30, kWhite), b(100, 30, kWhite);
  DrawText(&a, 0, 0, "Loss 12.5%:", kBlack);
  DrawText(&b, 0, 0, "LOSS 12.5%:", kBlack);
  EXPECT_EQ(a.data(), b.data());  // lower case drawn as upper case
  DrawText(&b, 0, 10, "~", kBlack);  // unknown glyph: a box
  EXPECT_EQ(b.at(0, 10), kBlack);
  Image l(20, 20, kWhite);
  DrawLine(&l, 0, 0, 19, 19, kBlack);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(l.at(i, i), kBlack);
  DrawLine(&l, -1000000000, 5, 1000000000, 5, kBlack);  // clipped, terminates
  EXPECT_EQ(l.at(10, 5), kBlack);
  DrawRect(&l, 2, 2, 5, 5, Rgb{1, 2, 3});
  EXPECT_EQ(l.at(2, 6), (Rgb{1, 2, 3}));
  EXPECT_EQ(l.at(4, 3), kWhite);
}

TEST(PlotTest, RendersSeriesAndRejectsBadInput) {
  LineSeries s1{"success", {0, 1, 2, 3}, {0.1, 0.4, 0.6, 0.9}, Rgb{255, 0, 0}};
  LineSeries s2{"loss", {0, 1, 2, 3}, {0.9, NAN, 0.3, 0.2}, std::nullopt};
  LinePlotOptions o;
  o.title = "Training";
  o.x_label = "iteration";
  o.y_label = "value";
  absl::StatusOr<Image> img = RenderLinePlot({s1, s2}, o);
  ASSERT_TRUE(img.ok()) << img.status();
  EXPECT_EQ(img->width(), 800);
  int red = 0;
  for (int y = 0; y < img->height(); ++y) {
    for (int x = 0; x < img->width(); ++x) red += img->at(x, y) == Rgb{255, 0, 0};
  }
  EXPECT_GT(red, 500);
  ASSERT_TRUE(WritePng(::testing::TempDir() + "/plot_test.png", *img).ok());
  LineSeries bad{"x", {0, 1}, {1}, std::nullopt};
  EXPECT_FALSE(RenderLinePlot({bad}, o).ok());
  LineSeries empty{"x", {NAN}, {1}, std::nullopt};
  EXPECT_FALSE(RenderLinePlot({empty}, o).ok());
  o.width = 100;
  EXPECT_FALSE(RenderLinePlot({s1}, o).ok());
}

TEST(PlotTest, BandsAreTintedUnderTheLineAndChecked) {
  LineSeries s{"mean", {0, 1, 2}, {0.5, 0.5, 0.5}, Rgb{0, 0, 255}, {0.2, 0.2, 0.2}, {0.8, 0.8, 0.8}};
  LinePlotOptions o;
  o.y_min = 0;
  o.y_max = 1;
  absl::StatusOr<Image> img = RenderLinePlot({s}, o);
  ASSERT_TRUE(img.ok()) << img.status();
  const Rgb tint{191, 191, 254};  // a quarter of the colour over white
  int tinted = 0, blue = 0;
  for (int y = 0; y < img->height(); ++y) {
    for (int x = 0; x < img->width(); ++x) {
      tinted += img->at(x, y) == tint;
      blue += img->at(x, y) == Rgb{0, 0, 255};
    }
  }
  // The band covers 60 % of the plot's height over its whole width; the line stays on top.
  EXPECT_GT(tinted, 0.5 * 0.6 * (800 - 90) * (500 - 70));
  EXPECT_GT(blue, 500);
  s.band_high.pop_back();
  EXPECT_FALSE(RenderLinePlot({s}, o).ok());
}

}  // namespace
}  // namespace e2eaff::viz

namespace e2eaff::viz {
namespace {

TEST(CloudPictureTest, ScoresColourTheCloudAndErrors) {
  geometry::Points pts;
  std::vector<float> scores;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) {
      pts.emplace_back(0.0f, i * 0.01f - 0.2f, j * 0.01f - 0.2f);  // a plane facing +x
      scores.push_back(i < 20 ? 0.0f : 1.0f);
    }
  }
  CloudPictureOptions o;
  o.title = "MAP";
  absl::StatusOr<Image> img = RenderScoredCloud(pts, scores, o);
  ASSERT_TRUE(img.ok()) << img.status();
  int lo = 0, hi = 0;
  for (int y = 0; y < img->height(); ++y) {
    for (int x = 0; x < img->width() - 60; ++x) {  // exclude the colour bar
      lo += img->at(x, y) == Turbo(0.0);
      hi += img->at(x, y) == Turbo(1.0);
    }
  }
  EXPECT_GT(lo, 1000);
  EXPECT_GT(hi, 1000);
  EXPECT_FALSE(RenderScoredCloud(pts, {}, o).ok());
  EXPECT_FALSE(RenderScoredCloud({}, {}, o).ok());
}

}  // namespace
}  // namespace e2eaff::viz
