// The object catalogue: which task objects exist, their split (train/test),
// family (door/drawer) and subcategory.
//
// Two on-disk forms, both read by LoadCatalogue(dir):
//  1. A generated catalogue: `dir/catalogue.json`
//       {"format": "e2eaff_catalogue", "version": 1, "seed": S,
//        "generator_version": V, "generator_config": {...},
//        "entries": [{"id", "object_dir" (relative to dir), "target_link",
//                     "family" ("door"/"drawer"), "subcategory",
//                     "split" ("train"/"test"), "content_hash"}, ...]}
//     with the objects under `dir/objects/<name>/` (PartNet-Mobility layout).
//  2. A PartNet-Mobility directory plus split lists: `dir/<object id>/` object
//     directories and `dir/splits.json` ({"train": [ids], "test": [ids]}) or
//     `dir/train.txt` + `dir/test.txt` (one object id per line, '#' comments).
//     splits.json may also hold "subcategories": {"<id>": "one_door_left", ...}
//     to label real objects (default: e2eaff_object.json's, else unknown).
//     Every target link of a listed object becomes a task object.
// GenerateCatalogue writes form 1 with the paper's split sizes (method.md §9):
// per door subcategory 11 train + 3 test (44 / 12 doors), per drawer
// subcategory 22 train + 8 test (44 / 16 drawers); one task object per
// generated object. Deterministic: the same seed and spec give byte-identical
// files. Objects that a loader cannot use are reported in problems (with the
// reason), the rest still load; a content-hash mismatch between catalogue.json
// and the files is reported and the entry is loaded with the new hash.
// Thread-compatible.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "assets/cabinet_generator.h"
#include "assets/partnet_loader.h"
#include "assets/subcategory.h"
#include "assets/task_object.h"

namespace e2eaff::assets {

inline constexpr int kCatalogueVersion = 1;
inline constexpr uint64_t kDefaultCatalogueSeed = 20230529;

struct CatalogueSpec {
  // Task objects per subcategory and split (method.md §9 defaults).
  std::map<Subcategory, std::pair<int, int>> counts = {
      {Subcategory::kOneDoorLeft, {11, 3}},   {Subcategory::kOneDoorRight, {11, 3}},
      {Subcategory::kTwoDoorLeft, {11, 3}},   {Subcategory::kTwoDoorRight, {11, 3}},
      {Subcategory::kDrawerNoDoor, {22, 8}},  {Subcategory::kDrawerWithDoor, {22, 8}}};
  GeneratorConfig generator;

  // Keys: "counts" ({"one_door_left": {"train": 11, "test": 3}, ...}),
  // "generator" (GeneratorConfig). Unknown keys / bad values rejected.
  static absl::StatusOr<CatalogueSpec> FromJson(const nlohmann::json& j);
};

struct CatalogueEntry {
  std::string id;
  std::string object_dir;  // absolute
  std::string target_link;
  TaskFamily family = TaskFamily::kDoor;
  Subcategory subcategory = Subcategory::kUnknown;
  Split split = Split::kTrain;
  std::string content_hash;
};

struct CatalogueSummary {
  std::string dir;
  uint64_t seed = 0;
  std::vector<CatalogueEntry> entries;
  // Number of task objects per (subcategory, split).
  std::map<std::pair<Subcategory, Split>, int> Counts() const;
};

// Progress callback: (done, total, id).
using ProgressFn = std::function<void(int, int, const std::string&)>;

absl::StatusOr<CatalogueSummary> GenerateCatalogue(const std::string& out_dir, uint64_t seed,
                                                   const CatalogueSpec& spec = {},
                                                   const ProgressFn& progress = nullptr);

struct CatalogueObject {
  TaskObject object;
  Split split = Split::kTrain;
  TaskFamily family = TaskFamily::kDoor;
};

struct Catalogue {
  std::string dir;
  int version = kCatalogueVersion;
  uint64_t seed = 0;
  bool generated = false;  // form 1
  std::vector<CatalogueObject> objects;
  std::vector<ObjectProblem> problems;

  // Filtered views (nullopt = any), in catalogue order.
  std::vector<const CatalogueObject*> Select(std::optional<TaskFamily> family,
                                             std::optional<Split> split) const;
  const CatalogueObject* Find(const std::string& id) const;
};

// How a run picks at most `max_objects` of a split's objects
// (`catalogue.select`): the first ones in catalogue order (a generated
// catalogue lists subcategory by subcategory, so these are all of one), or
// round-robin over the subcategories present (in order of first appearance),
// each subcategory's objects in catalogue order, so that the counts per
// subcategory differ by at most one unless a subcategory runs out.
enum class SelectMode { kFirst, kStratified };
std::string SelectModeName(SelectMode m);  // "first" / "stratified"
absl::StatusOr<SelectMode> ParseSelectMode(absl::string_view name);

// Up to `max_objects` (0 or more than there are = all) of `objects`, returned
// in their given (catalogue) order. Pure; the pointers are not dereferenced
// beyond reading object.subcategory.
std::vector<const CatalogueObject*> SelectUpTo(const std::vector<const CatalogueObject*>& objects,
                                               int max_objects, SelectMode mode);

absl::StatusOr<Catalogue> LoadCatalogue(const std::string& dir, const LoaderOptions& options = {});

// Reads catalogue.json only (no object loading).
absl::StatusOr<CatalogueSummary> ReadCatalogueIndex(const std::string& dir);

}  // namespace e2eaff::assets
