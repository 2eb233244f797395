// `e2eaffctl dataset render OBJECT --png OUT.png`: a picture of a catalogue
// object with its target part and its current affordance map.
//   - With a server (default --server 127.0.0.1:50051): Affordance.ObjectMap
//     gives the object's points (closed state, object frame), target mask and
//     current map; the PNG has two rows: the target part (red; the rest grey)
//     and the map (turbo colour scale), each from four views.
//   - With --no-map: only the target-part row, from the canonical cloud built
//     from --catalogue (cached as `dataset cloud` does).
// Exit codes: 0 written, 1 object / server / I/O errors, 2 usage.
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "assets/canonical_cloud.h"
#include "assets/catalogue.h"
#include "cli/client_options.h"
#include "cli/command.h"
#include "cli/map_picture.h"
#include "e2eaff/v1/affordance.grpc.pb.h"
#include "viz/png.h"

namespace e2eaff::cli {
namespace {

struct RenderOptions {
  ClientOptions client;
  std::string object_id;
  std::string catalogue_dir;
  std::string png;
  bool no_map = false;
  int panel_px = 320;
};

int Fail(int code, const std::string& what) {
  std::cerr << "e2eaffctl dataset render: error: " << what << "\n";
  return code;
}

int RunRender(const RenderOptions& o) {
  geometry::Points points;
  std::vector<uint8_t> mask;
  std::vector<float> scores;
  int64_t model_version = -1;
  std::string task;
  if (!o.no_map) {
    auto channel = MakeClientChannel(o.client);
    if (!channel.ok()) return Fail(kExitUsage, std::string(channel.status().message()));
    auto stub = v1::Affordance::NewStub(*channel);
    grpc::ClientContext ctx;
    if (auto st = PrepareContext(o.client, &ctx); !st.ok()) return Fail(kExitUsage, std::string(st.message()));
    v1::ObjectMapRequest req;
    req.set_object_id(o.object_id);
    v1::ObjectMapResponse resp;
    grpc::Status st = stub->ObjectMap(&ctx, req, &resp);
    if (!st.ok()) {
      return Fail(kExitFailure, absl::StrCat(o.client.address, ": ", st.error_message(), " (code ",
                                             static_cast<int>(st.error_code()), "); --no-map renders without a server"));
    }
    const auto& p = resp.points();
    if (p.shape_size() != 2 || p.shape(1) != 3 || p.values_size() != p.shape(0) * 3 ||
        resp.scores_size() != p.shape(0) || resp.target_mask_size() != p.shape(0)) {
      return Fail(kExitFailure, "the server's ObjectMap answer has inconsistent shapes");
    }
    for (int64_t i = 0; i < p.shape(0); ++i) {
      points.emplace_back(p.values(3 * i), p.values(3 * i + 1), p.values(3 * i + 2));
      mask.push_back(resp.target_mask(i) != 0.f);
      scores.push_back(resp.scores(i));
    }
    model_version = resp.model_version();
    task = v1::Task_Name(resp.task());
  } else {
    if (o.catalogue_dir.empty()) return Fail(kExitUsage, "--no-map needs --catalogue DIR");
    auto cat = assets::LoadCatalogue(o.catalogue_dir);
    if (!cat.ok()) return Fail(kExitFailure, std::string(cat.status().message()));
    const assets::CatalogueObject* obj = cat->Find(o.object_id);
    if (obj == nullptr) return Fail(kExitFailure, absl::StrCat("object '", o.object_id, "' is not in catalogue '", cat->dir, "'"));
    auto cloud = assets::GetCanonicalCloud(obj->object, {}, cat->dir + "/cache/clouds");
    if (!cloud.ok()) return Fail(kExitFailure, std::string(cloud.status().message()));
    const Eigen::Isometry3f part_in_object = obj->object.PartInObject(0.0).cast<float>();
    for (size_t i = 0; i < cloud->points.size(); ++i) {
      const bool on = cloud->on_target[i] != 0;
      points.push_back(on ? part_in_object * cloud->points[i] : cloud->points[i]);
      mask.push_back(on);
    }
  }
  int n_target = 0;
  for (uint8_t m : mask) n_target += m;
  MapPictureOptions po;
  po.panel_px = o.panel_px;
  po.color_bar = false;
  po.title = absl::StrCat(o.object_id, ": target part (red)");
  std::vector<float> ones(points.size(), 1.f);
  auto top = RenderMapViews(points, ones, mask, po);
  if (!top.ok()) return Fail(kExitFailure, std::string(top.status().message()));
  viz::Image out = *top;
  if (model_version >= 0) {
    po.color_bar = true;
    po.title = absl::StrCat("current map, ", task, " CP V", model_version);
    auto bottom = RenderMapViews(points, scores, mask, po);
    if (!bottom.ok()) return Fail(kExitFailure, std::string(bottom.status().message()));
    viz::Image both(top->width(), top->height() + bottom->height(), viz::kWhite);
    for (int y = 0; y < top->height(); ++y)
      for (int x = 0; x < top->width(); ++x) both.Set(x, y, top->at(x, y));
    for (int y = 0; y < bottom->height(); ++y)
      for (int x = 0; x < bottom->width(); ++x) both.Set(x, top->height() + y, bottom->at(x, y));
    out = std::move(both);
  }
  if (auto st = viz::WritePng(o.png, out); !st.ok()) return Fail(kExitFailure, std::string(st.message()));
  std::cout << absl::StrFormat("wrote %s: %s, %d points, %d on the target part", o.png, o.object_id, points.size(),
                               n_target);
  if (model_version >= 0) std::cout << absl::StrFormat(", map of model version %d", model_version);
  std::cout << "\n";
  return kExitOk;
}

}  // namespace

void RegisterDatasetRenderCommand(CLI::App& dataset, Action* action) {
  auto o = std::make_shared<RenderOptions>();
  CLI::App* r = dataset.add_subcommand("render", "PNG of an object with its target part and current affordance map");
  r->add_option("OBJECT", o->object_id, "task object id")->required();
  r->add_option("--png", o->png, "output PNG path")->required();
  r->add_option("--catalogue", o->catalogue_dir, "catalogue directory (for --no-map)");
  r->add_flag("--no-map", o->no_map, "no server: render the target part from the catalogue only");
  r->add_option("--panel-px", o->panel_px, "view size in pixels")->check(CLI::Range(64, 2048))->capture_default_str();
  AddClientOptions(r, &o->client);
  r->callback([o, action] { *action = [o] { return RunRender(*o); }; });
}

}  // namespace e2eaff::cli
