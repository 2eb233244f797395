#include "assets/catalogue.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "assets/content_hash.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

absl::StatusOr<nlohmann::json> ReadJson(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat("'", path, "' is not valid JSON"));
  return j;
}

absl::StatusOr<std::vector<std::string>> ReadIdList(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  std::vector<std::string> ids;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    ids.emplace_back(line);
  }
  return ids;
}

}  // namespace

std::map<std::pair<Subcategory, Split>, int> CatalogueSummary::Counts() const {
  std::map<std::pair<Subcategory, Split>, int> c;
  for (const CatalogueEntry& e : entries) ++c[{e.subcategory, e.split}];
  return c;
}

absl::StatusOr<CatalogueSpec> CatalogueSpec::FromJson(const nlohmann::json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("CatalogueSpec: expected a JSON object");
  CatalogueSpec spec;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() == "counts") {
      if (!it->is_object()) return absl::InvalidArgumentError("CatalogueSpec: 'counts' must be an object");
      for (auto c = it->begin(); c != it->end(); ++c) {
        absl::StatusOr<Subcategory> s = ParseSubcategory(c.key());
        if (!s.ok() || *s == Subcategory::kUnknown) {
          return absl::InvalidArgumentError(absl::StrCat("CatalogueSpec: counts: unknown subcategory '", c.key(), "'"));
        }
        if (!c->is_object()) return absl::InvalidArgumentError(absl::StrCat("CatalogueSpec: counts.", c.key(), " must be an object"));
        std::pair<int, int> v = spec.counts[*s];
        for (auto f = c->begin(); f != c->end(); ++f) {
          if (f.key() != "train" && f.key() != "test") {
            return absl::InvalidArgumentError(absl::StrCat("CatalogueSpec: counts.", c.key(), ": unknown key '", f.key(), "'"));
          }
          if (!f->is_number_integer() || f->get<int64_t>() < 0 || f->get<int64_t>() > 10000) {
            return absl::InvalidArgumentError(absl::StrCat("CatalogueSpec: counts.", c.key(), ".", f.key(),
                                                           " must be an integer in [0, 10000]"));
          }
          (f.key() == "train" ? v.first : v.second) = f->get<int>();
        }
        spec.counts[*s] = v;
      }
    } else if (it.key() == "generator") {
      absl::StatusOr<GeneratorConfig> g = GeneratorConfig::FromJson(*it);
      if (!g.ok()) return absl::InvalidArgumentError(absl::StrCat("CatalogueSpec: generator: ", g.status().message()));
      spec.generator = *g;
    } else {
      return absl::InvalidArgumentError(absl::StrCat("CatalogueSpec: unknown key '", it.key(), "'"));
    }
  }
  return spec;
}

absl::StatusOr<CatalogueSummary> GenerateCatalogue(const std::string& out_dir, uint64_t seed,
                                                   const CatalogueSpec& spec, const ProgressFn& progress) {
  std::error_code ec;
  if (fs::exists(out_dir)) {
    if (!fs::is_directory(out_dir)) return absl::InvalidArgumentError(absl::StrCat("'", out_dir, "' is not a directory"));
    const bool ours = fs::is_regular_file(fs::path(out_dir) / "catalogue.json");
    if (!ours && !fs::is_empty(out_dir)) {
      return absl::InvalidArgumentError(absl::StrCat("'", out_dir,
                                                     "' exists, is not empty and holds no catalogue.json; refusing to write there"));
    }
    if (ours) {
      fs::remove_all(fs::path(out_dir) / "objects", ec);
      if (ec) return absl::InternalError(absl::StrCat("cannot remove '", out_dir, "/objects': ", ec.message()));
    }
  }
  fs::create_directories(fs::path(out_dir) / "objects", ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", out_dir, "/objects': ", ec.message()));
  const std::string abs_dir = fs::absolute(out_dir).lexically_normal().string();

  int total = 0;
  for (const auto& [sub, c] : spec.counts) total += c.first + c.second;
  CatalogueSummary summary;
  summary.dir = abs_dir;
  summary.seed = seed;
  nlohmann::json entries = nlohmann::json::array();
  int done = 0;
  for (Subcategory sub : kGeneratedSubcategories) {
    auto it = spec.counts.find(sub);
    if (it == spec.counts.end()) continue;
    const int n = it->second.first + it->second.second;
    for (int i = 0; i < n; ++i) {
      const std::string name = absl::StrFormat("%s_%03d", SubcategoryName(sub), i);
      const uint64_t obj_seed = SplitMix64(seed ^ SplitMix64((static_cast<uint64_t>(sub) << 32) | static_cast<uint64_t>(i)));
      absl::StatusOr<GeneratedObject> obj = GenerateCabinet(sub, obj_seed, name, spec.generator);
      if (!obj.ok()) return obj.status();
      const std::string rel = absl::StrCat("objects/", name);
      if (absl::Status s = WriteGeneratedObject(*obj, abs_dir + "/" + rel); !s.ok()) return s;
      LoaderOptions lo;
      lo.only_link = obj->target_link;
      absl::StatusOr<ObjectLoadResult> loaded = LoadPartNetObject(abs_dir + "/" + rel, lo);
      if (!loaded.ok()) {
        return absl::InternalError(absl::StrCat("generated object '", name, "' does not load: ", loaded.status().message()));
      }
      CatalogueEntry e;
      e.id = name;
      e.object_dir = abs_dir + "/" + rel;
      e.target_link = obj->target_link;
      e.family = FamilyOf(sub);
      e.subcategory = sub;
      e.split = i < it->second.first ? Split::kTrain : Split::kTest;
      e.content_hash = loaded->objects.front().content_hash;
      entries.push_back({{"id", e.id},
                         {"object_dir", rel},
                         {"target_link", e.target_link},
                         {"family", FamilyName(e.family)},
                         {"subcategory", SubcategoryName(sub)},
                         {"split", SplitName(e.split)},
                         {"seed", obj_seed},
                         {"content_hash", e.content_hash}});
      summary.entries.push_back(std::move(e));
      ++done;
      if (progress) progress(done, total, name);
    }
  }
  nlohmann::json cat;
  cat["format"] = "e2eaff_catalogue";
  cat["version"] = kCatalogueVersion;
  cat["seed"] = seed;
  cat["generator_version"] = kGeneratorVersion;
  cat["generator_config"] = spec.generator.ToJson();
  cat["entries"] = entries;
  if (absl::Status s = WriteStringToFile(abs_dir + "/catalogue.json", cat.dump(2) + "\n"); !s.ok()) return s;
  return summary;
}

absl::StatusOr<CatalogueSummary> ReadCatalogueIndex(const std::string& dir) {
  const std::string path = dir + "/catalogue.json";
  absl::StatusOr<nlohmann::json> j = ReadJson(path);
  if (!j.ok()) return j.status();
  auto bad = [&](const std::string& why) { return absl::InvalidArgumentError(absl::StrCat(path, ": ", why)); };
  if (!j->is_object() || j->value("format", "") != "e2eaff_catalogue") return bad("'format' must be \"e2eaff_catalogue\"");
  if (!j->contains("version") || !(*j)["version"].is_number_integer()) return bad("'version' must be an integer");
  if ((*j)["version"].get<int>() != kCatalogueVersion) {
    return bad(absl::StrCat("version ", (*j)["version"].get<int>(), " is not supported (expected ", kCatalogueVersion, ")"));
  }
  if (!j->contains("entries") || !(*j)["entries"].is_array()) return bad("'entries' must be an array");
  CatalogueSummary s;
  s.dir = fs::absolute(dir).lexically_normal().string();
  if (j->contains("seed") && (*j)["seed"].is_number_unsigned()) s.seed = (*j)["seed"].get<uint64_t>();
  std::set<std::string> ids;
  int idx = 0;
  for (const nlohmann::json& e : (*j)["entries"]) {
    const std::string where = absl::StrCat("entries[", idx++, "]");
    if (!e.is_object()) return bad(absl::StrCat(where, " must be an object"));
    for (const char* key : {"id", "object_dir", "target_link", "family", "subcategory", "split", "content_hash"}) {
      if (!e.contains(key) || !e[key].is_string()) return bad(absl::StrCat(where, ".", key, " must be a string"));
    }
    CatalogueEntry c;
    c.id = e["id"].get<std::string>();
    if (!ids.insert(c.id).second) return bad(absl::StrCat(where, ".id '", c.id, "' is duplicated"));
    const std::string rel = e["object_dir"].get<std::string>();
    if (rel.empty() || rel[0] == '/' || rel.find("..") != std::string::npos) {
      return bad(absl::StrCat(where, ".object_dir must be a relative path inside the catalogue"));
    }
    c.object_dir = s.dir + "/" + rel;
    c.target_link = e["target_link"].get<std::string>();
    absl::StatusOr<TaskFamily> f = ParseFamily(e["family"].get<std::string>());
    if (!f.ok()) return bad(absl::StrCat(where, ".family: ", f.status().message()));
    absl::StatusOr<Subcategory> sub = ParseSubcategory(e["subcategory"].get<std::string>());
    if (!sub.ok()) return bad(absl::StrCat(where, ".subcategory: ", sub.status().message()));
    absl::StatusOr<Split> sp = ParseSplit(e["split"].get<std::string>());
    if (!sp.ok()) return bad(absl::StrCat(where, ".split: ", sp.status().message()));
    c.family = *f;
    c.subcategory = *sub;
    c.split = *sp;
    c.content_hash = e["content_hash"].get<std::string>();
    s.entries.push_back(std::move(c));
  }
  return s;
}

std::vector<const CatalogueObject*> Catalogue::Select(std::optional<TaskFamily> family,
                                                      std::optional<Split> split) const {
  std::vector<const CatalogueObject*> out;
  for (const CatalogueObject& o : objects) {
    if (family && o.family != *family) continue;
    if (split && o.split != *split) continue;
    out.push_back(&o);
  }
  return out;
}

std::string SelectModeName(SelectMode m) { return m == SelectMode::kFirst ? "first" : "stratified"; }

absl::StatusOr<SelectMode> ParseSelectMode(absl::string_view name) {
  if (name == "first") return SelectMode::kFirst;
  if (name == "stratified") return SelectMode::kStratified;
  return absl::InvalidArgumentError(absl::StrCat("must be \"first\" or \"stratified\", got \"", name, "\""));
}

std::vector<const CatalogueObject*> SelectUpTo(const std::vector<const CatalogueObject*>& objects,
                                               int max_objects, SelectMode mode) {
  const size_t n = objects.size();
  if (max_objects <= 0 || static_cast<size_t>(max_objects) >= n) return objects;
  if (mode == SelectMode::kFirst) return {objects.begin(), objects.begin() + max_objects};
  // Indices per subcategory, groups in order of first appearance.
  std::vector<Subcategory> order;
  std::map<Subcategory, std::vector<size_t>> groups;
  for (size_t i = 0; i < n; ++i) {
    const Subcategory s = objects[i]->object.subcategory;
    if (groups.find(s) == groups.end()) order.push_back(s);
    groups[s].push_back(i);
  }
  std::vector<bool> taken(n, false);
  int left = max_objects;
  for (size_t round = 0; left > 0; ++round) {
    for (Subcategory s : order) {
      const std::vector<size_t>& g = groups[s];
      if (round < g.size() && left > 0) {
        taken[g[round]] = true;
        --left;
      }
    }
  }
  std::vector<const CatalogueObject*> out;
  for (size_t i = 0; i < n; ++i) {
    if (taken[i]) out.push_back(objects[i]);
  }
  return out;
}

const CatalogueObject* Catalogue::Find(const std::string& id) const {
  for (const CatalogueObject& o : objects) {
    if (o.object.id == id) return &o;
  }
  return nullptr;
}

absl::StatusOr<Catalogue> LoadCatalogue(const std::string& dir, const LoaderOptions& options) {
  if (!fs::is_directory(dir)) return absl::NotFoundError(absl::StrCat("catalogue '", dir, "' is not a directory"));
  Catalogue cat;
  cat.dir = fs::absolute(dir).lexically_normal().string();
  if (fs::is_regular_file(fs::path(dir) / "catalogue.json")) {
    absl::StatusOr<CatalogueSummary> index = ReadCatalogueIndex(dir);
    if (!index.ok()) return index.status();
    cat.generated = true;
    cat.seed = index->seed;
    for (const CatalogueEntry& e : index->entries) {
      LoaderOptions lo = options;
      lo.only_link = e.target_link;
      absl::StatusOr<ObjectLoadResult> r = LoadPartNetObject(e.object_dir, lo);
      if (!r.ok()) {
        cat.problems.push_back({e.object_dir, absl::StrCat("entry '", e.id, "': ", r.status().message())});
        continue;
      }
      CatalogueObject o;
      o.object = std::move(r->objects.front());
      if (o.object.content_hash != e.content_hash) {
        cat.problems.push_back({e.object_dir, absl::StrCat("entry '", e.id, "': content hash changed (catalogue ",
                                                           e.content_hash.substr(0, 12), ", files ",
                                                           o.object.content_hash.substr(0, 12),
                                                           "); loaded the files as they are")});
      }
      o.object.id = e.id;
      if (o.object.subcategory == Subcategory::kUnknown) o.object.subcategory = e.subcategory;
      o.split = e.split;
      o.family = FamilyOf(o.object);
      if (o.family != e.family) {
        cat.problems.push_back({e.object_dir, absl::StrCat("entry '", e.id, "': family '", FamilyName(e.family),
                                                           "' does not match the target joint; skipped")});
        continue;
      }
      cat.objects.push_back(std::move(o));
    }
    return cat;
  }
  // Form 2: PartNet-Mobility directory with split lists.
  std::map<std::string, Split> split_of;
  std::map<std::string, Subcategory> subcategory_of;
  std::vector<std::pair<std::string, Split>> listed;
  auto add_ids = [&](const std::vector<std::string>& ids, Split s, const std::string& src) -> absl::Status {
    for (const std::string& id : ids) {
      if (id.empty() || id.find('/') != std::string::npos || id == "." || id == "..") {
        return absl::InvalidArgumentError(absl::StrCat(src, ": bad object id '", id, "'"));
      }
      if (!split_of.emplace(id, s).second) {
        return absl::InvalidArgumentError(absl::StrCat(src, ": object id '", id, "' listed twice"));
      }
      listed.push_back({id, s});
    }
    return absl::OkStatus();
  };
  const fs::path sj = fs::path(dir) / "splits.json";
  if (fs::is_regular_file(sj)) {
    absl::StatusOr<nlohmann::json> j = ReadJson(sj.string());
    if (!j.ok()) return j.status();
    if (!j->is_object()) return absl::InvalidArgumentError(absl::StrCat(sj.string(), ": expected an object"));
    for (auto it = j->begin(); it != j->end(); ++it) {
      if (it.key() == "subcategories") {
        if (!it->is_object()) return absl::InvalidArgumentError(absl::StrCat(sj.string(), ": 'subcategories' must be an object"));
        for (auto sc = it->begin(); sc != it->end(); ++sc) {
          absl::StatusOr<Subcategory> sub =
              sc->is_string() ? ParseSubcategory(sc->get<std::string>())
                              : absl::StatusOr<Subcategory>(absl::InvalidArgumentError("must be a string"));
          if (!sub.ok()) {
            return absl::InvalidArgumentError(
                absl::StrCat(sj.string(), ": subcategories.", sc.key(), ": ", sub.status().message()));
          }
          subcategory_of[sc.key()] = *sub;
        }
        continue;
      }
      absl::StatusOr<Split> s = ParseSplit(it.key());
      if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat(sj.string(), ": ", s.status().message()));
      if (!it->is_array()) return absl::InvalidArgumentError(absl::StrCat(sj.string(), ": '", it.key(), "' must be an array"));
      std::vector<std::string> ids;
      for (const auto& v : *it) {
        if (v.is_string()) ids.push_back(v.get<std::string>());
        else if (v.is_number_integer()) ids.push_back(std::to_string(v.get<int64_t>()));
        else return absl::InvalidArgumentError(absl::StrCat(sj.string(), ": '", it.key(), "' must hold ids"));
      }
      if (absl::Status st = add_ids(ids, *s, sj.string()); !st.ok()) return st;
    }
  } else if (fs::is_regular_file(fs::path(dir) / "train.txt") || fs::is_regular_file(fs::path(dir) / "test.txt")) {
    for (Split s : {Split::kTrain, Split::kTest}) {
      const fs::path p = fs::path(dir) / (SplitName(s) + ".txt");
      if (!fs::is_regular_file(p)) continue;
      absl::StatusOr<std::vector<std::string>> ids = ReadIdList(p.string());
      if (!ids.ok()) return ids.status();
      if (absl::Status st = add_ids(*ids, s, p.string()); !st.ok()) return st;
    }
  } else {
    return absl::NotFoundError(absl::StrCat("catalogue '", dir,
                                            "' has neither catalogue.json nor split lists (splits.json or train.txt/test.txt)"));
  }
  for (const auto& [id, split] : listed) {
    const std::string odir = cat.dir + "/" + id;
    absl::StatusOr<ObjectLoadResult> r = LoadPartNetObject(odir, options);
    if (!r.ok()) {
      cat.problems.push_back({odir, std::string(r.status().message())});
      continue;
    }
    for (std::string& p : r->problems) cat.problems.push_back({odir, std::move(p)});
    for (TaskObject& t : r->objects) {
      CatalogueObject o;
      o.object = std::move(t);
      if (auto sc = subcategory_of.find(id); sc != subcategory_of.end()) o.object.subcategory = sc->second;
      o.split = split;
      o.family = FamilyOf(o.object);
      cat.objects.push_back(std::move(o));
    }
  }
  return cat;
}

}  // namespace e2eaff::assets
