// `e2eaffctl dataset {generate, inspect, cloud}`: object catalogue tools.
//   dataset generate --out DIR [--seed S] [--spec SPEC.json] [--quiet]
//   dataset inspect DIR [--json]
//   dataset cloud OBJECT --catalogue DIR --out CLOUD.ply [--config CLOUD.json]
//                 [--cache-dir DIR] [--ascii] [--threads N]
#include <chrono>
#include <cstdint>
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "assets/canonical_cloud.h"
#include "assets/catalogue.h"
#include "assets/cabinet_generator.h"
#include "assets/content_hash.h"
#include "assets/subcategory.h"
#include "cli/command.h"
#include "geometry/ply_io.h"

namespace e2eaff::cli {
namespace {

using assets::Split;
using assets::Subcategory;

struct DatasetOptions {
  std::string out_dir;
  uint64_t seed = assets::kDefaultCatalogueSeed;
  std::string spec_path;
  bool quiet = false;
  std::string inspect_dir;
  bool json = false;
  std::string object_id;
  std::string catalogue_dir;
  std::string ply_out;
  std::string cloud_config_path;
  std::string cache_dir;
  bool ascii = false;
  int threads = 1;
};

int Fail(const std::string& what) {
  std::cerr << "e2eaffctl: error: " << what << "\n";
  return kExitFailure;
}

absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path) {
  absl::StatusOr<std::string> text = assets::ReadFileToString(path);
  if (!text.ok()) return text.status();
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded()) return absl::InvalidArgumentError("'" + path + "' is not valid JSON");
  return j;
}

int RunGenerate(const DatasetOptions& o) {
  assets::CatalogueSpec spec;
  if (!o.spec_path.empty()) {
    absl::StatusOr<nlohmann::json> j = ReadJsonFile(o.spec_path);
    if (!j.ok()) return Fail(std::string(j.status().message()));
    absl::StatusOr<assets::CatalogueSpec> s = assets::CatalogueSpec::FromJson(*j);
    if (!s.ok()) return Fail(o.spec_path + ": " + std::string(s.status().message()));
    spec = *s;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto progress = [&](int done, int total, const std::string& id) {
    if (o.quiet) return;
    if (done == total || done % 10 == 0) {
      std::cerr << absl::StrFormat("[%3d/%3d] %s\n", done, total, id);
    }
  };
  absl::StatusOr<assets::CatalogueSummary> s = assets::GenerateCatalogue(o.out_dir, o.seed, spec, progress);
  if (!s.ok()) return Fail(std::string(s.status().message()));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << absl::StrFormat("generated %d task objects (seed %d) in %s in %.2f s\n", s->entries.size(), o.seed,
                               s->dir, secs);
  return kExitOk;
}

int RunInspect(const DatasetOptions& o) {
  absl::StatusOr<assets::Catalogue> cat = assets::LoadCatalogue(o.inspect_dir);
  if (!cat.ok()) return Fail(std::string(cat.status().message()));
  std::map<std::pair<Subcategory, Split>, int> counts;
  for (const assets::CatalogueObject& c : cat->objects) ++counts[{c.object.subcategory, c.split}];
  if (o.json) {
    nlohmann::json j;
    j["dir"] = cat->dir;
    j["generated"] = cat->generated;
    j["seed"] = cat->seed;
    nlohmann::json subs = nlohmann::json::object();
    for (const auto& [k, n] : counts) subs[assets::SubcategoryName(k.first)][assets::SplitName(k.second)] = n;
    for (auto& [name, v] : subs.items()) {
      if (!v.contains("train")) v["train"] = 0;
      if (!v.contains("test")) v["test"] = 0;
    }
    j["subcategories"] = subs;
    int fam[2][2] = {{0, 0}, {0, 0}};
    for (const assets::CatalogueObject& c : cat->objects) ++fam[static_cast<int>(c.family)][static_cast<int>(c.split)];
    j["families"] = {{"door", {{"train", fam[0][0]}, {"test", fam[0][1]}}},
                     {"drawer", {{"train", fam[1][0]}, {"test", fam[1][1]}}}};
    nlohmann::json objs = nlohmann::json::array();
    for (const assets::CatalogueObject& c : cat->objects) {
      const assets::TaskObject& t = c.object;
      const Eigen::Vector3d size = t.bounds_max_in_object - t.bounds_min_in_object;
      objs.push_back({{"id", t.id},
                      {"family", assets::FamilyName(c.family)},
                      {"subcategory", assets::SubcategoryName(t.subcategory)},
                      {"split", assets::SplitName(c.split)},
                      {"target_link", t.target_link},
                      {"joint", t.joint_kind == assets::JointKind::kRevolute ? "revolute" : "prismatic"},
                      {"q_open_limit", t.q_open_limit},
                      {"has_handle", t.has_handle},
                      {"handle_in_part", {t.handle_in_part.x(), t.handle_in_part.y(), t.handle_in_part.z()}},
                      {"open_dir", t.open_dir},
                      {"size_m", {size.x(), size.y(), size.z()}},
                      {"target_boxes", t.target.boxes.size()},
                      {"content_hash", t.content_hash},
                      {"asset_dir", t.asset_dir}});
    }
    j["objects"] = objs;
    nlohmann::json probs = nlohmann::json::array();
    for (const assets::ObjectProblem& p : cat->problems) probs.push_back({{"object_dir", p.object_dir}, {"reason", p.reason}});
    j["problems"] = probs;
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "catalogue " << cat->dir << (cat->generated ? " (generated, seed " + std::to_string(cat->seed) + ")" : " (PartNet-Mobility)") << "\n";
    std::cout << absl::StrFormat("%-18s %6s %6s\n", "subcategory", "train", "test");
    for (Subcategory s : assets::kGeneratedSubcategories) {
      std::cout << absl::StrFormat("%-18s %6d %6d\n", assets::SubcategoryName(s), counts[{s, Split::kTrain}],
                                   counts[{s, Split::kTest}]);
    }
    if (counts.count({Subcategory::kUnknown, Split::kTrain}) || counts.count({Subcategory::kUnknown, Split::kTest})) {
      std::cout << absl::StrFormat("%-18s %6d %6d\n", "unknown", counts[{Subcategory::kUnknown, Split::kTrain}],
                                   counts[{Subcategory::kUnknown, Split::kTest}]);
    }
    std::cout << "\n" << absl::StrFormat("%-26s %-6s %-16s %-5s %-7s %-9s %-7s %s\n", "id", "family", "subcategory",
                                         "split", "link", "q_open", "handle", "size_m (x y z)");
    for (const assets::CatalogueObject& c : cat->objects) {
      const assets::TaskObject& t = c.object;
      const Eigen::Vector3d size = t.bounds_max_in_object - t.bounds_min_in_object;
      std::cout << absl::StrFormat("%-26s %-6s %-16s %-5s %-7s %-9.3f %-7s %.2f %.2f %.2f\n", t.id,
                                   assets::FamilyName(c.family), assets::SubcategoryName(t.subcategory),
                                   assets::SplitName(c.split), t.target_link, t.q_open_limit,
                                   t.has_handle ? "yes" : "no", size.x(), size.y(), size.z());
    }
    for (const assets::ObjectProblem& p : cat->problems) std::cout << "problem: " << p.reason << "\n";
  }
  return kExitOk;
}

int RunCloud(const DatasetOptions& o) {
  assets::CanonicalCloudConfig config;
  if (!o.cloud_config_path.empty()) {
    absl::StatusOr<nlohmann::json> j = ReadJsonFile(o.cloud_config_path);
    if (!j.ok()) return Fail(std::string(j.status().message()));
    absl::StatusOr<assets::CanonicalCloudConfig> c = assets::CanonicalCloudConfig::FromJson(*j);
    if (!c.ok()) return Fail(o.cloud_config_path + ": " + std::string(c.status().message()));
    config = *c;
  }
  config.num_threads = o.threads;
  absl::StatusOr<assets::Catalogue> cat = assets::LoadCatalogue(o.catalogue_dir);
  if (!cat.ok()) return Fail(std::string(cat.status().message()));
  const assets::CatalogueObject* obj = cat->Find(o.object_id);
  if (obj == nullptr) {
    return Fail("object '" + o.object_id + "' is not in catalogue '" + cat->dir +
                "' (see `e2eaffctl dataset inspect " + o.catalogue_dir + "`)");
  }
  const std::string cache_dir = o.cache_dir.empty() ? cat->dir + "/cache/clouds" : o.cache_dir;
  std::cerr << "building canonical cloud of " << o.object_id << " (cache " << cache_dir << ")...\n";
  const auto t0 = std::chrono::steady_clock::now();
  assets::CloudCacheStatus cs;
  absl::StatusOr<geometry::LabeledCloud> cloud = assets::GetCanonicalCloud(obj->object, config, cache_dir, &cs);
  if (!cloud.ok()) return Fail(std::string(cloud.status().message()));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Moving points are stored in the part frame; the PLY shows the object as
  // it stands (closed), so map them back to the object frame.
  geometry::PlyPointCloud ply;
  const Eigen::Isometry3f part_in_object = obj->object.PartInObject(0.0).cast<float>();
  int n_target = 0;
  geometry::PlyUcharProperty mask{"mask", {}};
  for (size_t i = 0; i < cloud->points.size(); ++i) {
    const bool on = cloud->on_target[i] != 0;
    n_target += on;
    ply.points.push_back(on ? part_in_object * cloud->points[i] : cloud->points[i]);
    ply.colors.push_back(on ? std::array<uint8_t, 3>{230, 60, 40} : std::array<uint8_t, 3>{170, 170, 170});
    mask.values.push_back(on ? 1 : 0);
  }
  ply.uchar_properties.push_back(std::move(mask));
  if (absl::Status s = geometry::WritePlyFile(
          o.ply_out, ply, o.ascii ? geometry::PlyFormat::kAscii : geometry::PlyFormat::kBinaryLittleEndian);
      !s.ok()) {
    return Fail(std::string(s.message()));
  }
  std::cout << absl::StrFormat("wrote %s: %d points, %d on the target part (%s), object frame; cache %s in %.2f s\n",
                               o.ply_out, cloud->points.size(), n_target, obj->object.target_link,
                               cs.hit ? "hit" : "miss", secs);
  return kExitOk;
}

}  // namespace

void RegisterDatasetCommand(CLI::App& app, Action* action) {
  auto opts = std::make_shared<DatasetOptions>();
  CLI::App* ds = app.add_subcommand("dataset", "Generate and inspect object catalogues, build canonical clouds");
  ds->require_subcommand(1);

  CLI::App* gen = ds->add_subcommand("generate", "Generate the default procedural catalogue (paper split sizes)");
  gen->add_option("--out", opts->out_dir, "Output catalogue directory (created; must be empty or a catalogue)")->required();
  gen->add_option("--seed", opts->seed, "Catalogue seed")->capture_default_str();
  gen->add_option("--spec", opts->spec_path, "CatalogueSpec JSON (counts, generator ranges)")->check(CLI::ExistingFile);
  gen->add_flag("--quiet", opts->quiet, "No progress output");
  gen->callback([opts, action]() { *action = [opts]() { return RunGenerate(*opts); }; });

  CLI::App* ins = ds->add_subcommand("inspect", "List a catalogue's subcategories, split counts and objects");
  ins->add_option("DIR", opts->inspect_dir, "Catalogue directory")->required();
  ins->add_flag("--json", opts->json, "Machine-readable output");
  ins->callback([opts, action]() { *action = [opts]() { return RunInspect(*opts); }; });

  CLI::App* cl = ds->add_subcommand("cloud", "Write an object's canonical cloud as PLY (mask as a vertex property)");
  cl->add_option("OBJECT", opts->object_id, "Task object id (see dataset inspect)")->required();
  cl->add_option("--catalogue", opts->catalogue_dir, "Catalogue directory")->required();
  cl->add_option("--out", opts->ply_out, "Output PLY path")->required();
  cl->add_option("--config", opts->cloud_config_path, "CanonicalCloudConfig JSON")->check(CLI::ExistingFile);
  cl->add_option("--cache-dir", opts->cache_dir, "Cloud cache directory (default CATALOGUE/cache/clouds)");
  cl->add_flag("--ascii", opts->ascii, "ASCII PLY instead of binary little-endian");
  cl->add_option("--threads", opts->threads, "FPS threads")->check(CLI::Range(1, 64))->capture_default_str();
  cl->callback([opts, action]() { *action = [opts]() { return RunCloud(*opts); }; });
}

}  // namespace e2eaff::cli
