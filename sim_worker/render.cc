#include "sim_worker/render.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "viz/draw.h"
#include "sim_worker/episode.h"
#include "viz/camera.h"
#include "viz/png.h"
#include "viz/render.h"

namespace e2eaff::sim {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;
using nlohmann::json;

Isometry3d PoseFrom(const json& p) {
  Isometry3d x = Isometry3d::Identity();
  x.translation() = Vector3d(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  x.linear() = Eigen::Quaterniond(p[3].get<double>(), p[4].get<double>(), p[5].get<double>(),
                                  p[6].get<double>())
                   .normalized()
                   .toRotationMatrix();
  return x;
}

struct Box {
  Isometry3d x;
  Vector3d half;
};

Box BoxFrom(const json& b) {
  Box out;
  out.x = Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    out.x.translation()[i] = b["center"][i].get<double>();
    out.half[i] = b["half"][i].get<double>();
    for (int j = 0; j < 3; ++j) out.x.linear()(i, j) = b["rotation"][3 * i + j].get<double>();
  }
  return out;
}

void DrawBox(viz::Renderer& r, const Isometry3d& frame, const Box& b, viz::Rgb color) {
  Vector3d c[8];
  for (int k = 0; k < 8; ++k) {
    const Vector3d s((k & 1) ? 1 : -1, (k & 2) ? 1 : -1, (k & 4) ? 1 : -1);
    c[k] = frame * (b.x * Vector3d(s.cwiseProduct(b.half)));
  }
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) r.DrawTriangle(c[t[0]], c[t[1]], c[t[2]], color);
}

// A capsule drawn as a 10-sided prism extended by r at both ends.
void DrawCapsule(viz::Renderer& r, const Vector3d& a0, const Vector3d& b0, double rad,
                 viz::Rgb color) {
  Vector3d d = b0 - a0;
  Vector3d axis = d.norm() > 1e-9 ? Vector3d(d.normalized()) : Vector3d::UnitZ();
  const Vector3d a = a0 - rad * axis, b = b0 + rad * axis;
  Vector3d u = axis.unitOrthogonal(), v = axis.cross(u);
  const int n = 10;
  for (int i = 0; i < n; ++i) {
    const double t0 = 2 * M_PI * i / n, t1 = 2 * M_PI * (i + 1) / n;
    const Vector3d o0 = rad * (std::cos(t0) * u + std::sin(t0) * v);
    const Vector3d o1 = rad * (std::cos(t1) * u + std::sin(t1) * v);
    r.DrawTriangle(a + o0, b + o0, b + o1, color);
    r.DrawTriangle(a + o0, b + o1, a + o1, color);
    r.DrawTriangle(a, a + o0, a + o1, color);
    r.DrawTriangle(b, b + o1, b + o0, color);
  }
}

// The step's numbers in the top-left corner: what the reward paid for and
// whether the hand was near, grasping, the task met. Fields absent from
// older episode files are left out.
void DrawStepText(const json& st, const std::string& task, const std::string& object, viz::Image* image) {
  auto num = [&](const json& j, const char* k) { return j.contains(k) && j[k].is_number() ? j[k].get<double>() : 0.0; };
  auto flag = [&](const char* k) { return st.contains(k) && st[k].is_boolean() && st[k].get<bool>(); };
  std::string text = absl::StrFormat("%s %s\nstep %d  q %.3f  reward %.2f", task, object.substr(0, 28),
                                     static_cast<int>(num(st, "step")), num(st, "q"), num(st, "reward"));
  if (st.contains("terms") && st["terms"].is_object()) {
    const json& t = st["terms"];
    absl::StrAppendFormat(&text, "\nd %.3f m  dist %.2f  rot %.2f  q %.2f\ngrip %.2f  offset %.2f  mpr %.3f",
                          num(t, "d"), num(t, "dist"), num(t, "rot"), num(t, "q"), num(t, "grip"), num(t, "offset"),
                          num(t, "mpr"));
  }
  std::string flags;
  if (flag("near_handle")) flags += "near ";
  if (flag("grasped")) flags += "GRASP ";
  if (flag("success")) flags += "SUCCESS ";
  if (flag("from_demo")) flags += "(demo start)";
  if (!flags.empty()) text += "\n" + flags;
  viz::DrawText(image, 6, 6, text, viz::Rgb{20, 20, 20}, 1);
}

}  // namespace

absl::StatusOr<int> RenderEpisodeFile(const std::string& path, const std::string& out_dir,
                                      const RenderOptions& o) {
  if (o.width < 16 || o.height < 16 || o.width > 8192 || o.height > 8192)
    return absl::InvalidArgumentError(absl::StrCat("render: width/height must be in [16, 8192], got ", o.width, "x", o.height));
  if (o.every < 1) return absl::InvalidArgumentError("render: every must be >= 1");
  auto ep = ReadEpisodeJson(path);
  if (!ep.ok()) return ep.status();
  const json& j = *ep;
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return absl::InvalidArgumentError(absl::StrCat(out_dir, ": cannot create: ", ec.message()));
  try {
    std::vector<Box> body, target;
    for (const auto& b : j["geometry"]["body_boxes_world"]) body.push_back(BoxFrom(b));
    for (const auto& b : j["geometry"]["target_boxes_part"]) target.push_back(BoxFrom(b));
    const json& links = j["geometry"]["robot_links"];
    // Fixed camera: front-left of the object, above, looking at the middle
    // between the object and the robot root.
    const json& steps = j["steps"];
    if (steps.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": no steps"));
    Vector3d lo = Vector3d::Constant(1e9), hi = Vector3d::Constant(-1e9);
    for (const auto& b : body) {
      lo = lo.cwiseMin(b.x.translation() - b.half.norm() * Vector3d::Ones());
      hi = hi.cwiseMax(b.x.translation() + b.half.norm() * Vector3d::Ones());
    }
    const Vector3d root(steps[0]["root"][0].get<double>(), steps[0]["root"][1].get<double>(),
                        steps[0]["root"][2].get<double>());
    const Vector3d look = 0.5 * (0.5 * (lo + hi) + root);
    const double span = std::max(1.0, (hi - lo).norm());
    auto cam = viz::PinholeCamera::LookAt(look + Vector3d(1.0, -1.3, 0.9) * span, look,
                                          Vector3d::UnitZ(), 0.7, o.width, o.height);
    if (!cam.ok()) return cam.status();
    int written = 0;
    const int n = static_cast<int>(steps.size());
    for (int s = 0; s < n; ++s) {
      if (s % o.every != 0 && s != n - 1) continue;
      const json& st = steps[s];
      viz::Renderer r(*cam, viz::Rgb{235, 238, 242});
      for (const auto& b : body) DrawBox(r, Isometry3d::Identity(), b, viz::Rgb{170, 140, 110});
      const Isometry3d part = PoseFrom(st["part"]);
      for (const auto& b : target) DrawBox(r, part, b, viz::Rgb{90, 140, 200});
      for (size_t l = 0; l < links.size() && l < st["links"].size(); ++l) {
        const Isometry3d lx = PoseFrom(st["links"][l]);
        const bool finger = links[l]["name"].get<std::string>().find("finger") != std::string::npos;
        for (const auto& c : links[l]["capsules"]) {
          const Vector3d a(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
          const Vector3d b(c[3].get<double>(), c[4].get<double>(), c[5].get<double>());
          DrawCapsule(r, lx * a, lx * b, c[6].get<double>(),
                      finger ? viz::Rgb{60, 60, 60} : viz::Rgb{225, 225, 225});
        }
      }
      // Contacts of this step (target-part frame) as red dots.
      geometry::Points pts;
      for (const auto& c : st["contacts"])
        pts.push_back((part * Vector3d(c[0].get<double>(), c[1].get<double>(), c[2].get<double>())).cast<float>());
      if (!pts.empty()) r.DrawPoints(pts, {}, 3, viz::Rgb{220, 30, 30});
      DrawStepText(st, j.value("task", std::string()), j.value("object", std::string()), &r.mutable_image());
      char name[64];
      std::snprintf(name, sizeof(name), "frame_%05d.png", s);
      if (absl::Status w = viz::WritePng((std::filesystem::path(out_dir) / name).string(), r.image()); !w.ok()) return w;
      ++written;
    }
    return written;
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": malformed episode: ", e.what()));
  }
}

}  // namespace e2eaff::sim
