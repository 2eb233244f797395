// Default catalogue: exact split sizes, determinism (byte-identical files for
// the same seed), filtering, content-hash change detection, split-list form.
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "assets/canonical_cloud.h"
#include "assets/catalogue.h"
#include "assets/content_hash.h"
#include "test_util.h"

namespace e2eaff::assets {
namespace {

namespace fs = std::filesystem;
using testing::FreshDir;

class DefaultCatalogueTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(FreshDir("default_cat"));
    auto s = GenerateCatalogue(*dir_, 7);
    ASSERT_TRUE(s.ok()) << s.status();
    summary_ = new CatalogueSummary(*s);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete summary_;
  }
  static std::string* dir_;
  static CatalogueSummary* summary_;
};
std::string* DefaultCatalogueTest::dir_ = nullptr;
CatalogueSummary* DefaultCatalogueTest::summary_ = nullptr;

TEST_F(DefaultCatalogueTest, PaperSplitSizes) {
  auto counts = summary_->Counts();
  for (Subcategory s : {Subcategory::kOneDoorLeft, Subcategory::kOneDoorRight, Subcategory::kTwoDoorLeft,
                        Subcategory::kTwoDoorRight}) {
    EXPECT_EQ((counts[{s, Split::kTrain}]), 11) << SubcategoryName(s);
    EXPECT_EQ((counts[{s, Split::kTest}]), 3) << SubcategoryName(s);
  }
  for (Subcategory s : {Subcategory::kDrawerNoDoor, Subcategory::kDrawerWithDoor}) {
    EXPECT_EQ((counts[{s, Split::kTrain}]), 22) << SubcategoryName(s);
    EXPECT_EQ((counts[{s, Split::kTest}]), 8) << SubcategoryName(s);
  }
  absl::StatusOr<Catalogue> c = LoadCatalogue(*dir_);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_TRUE(c->problems.empty()) << c->problems[0].reason;
  EXPECT_TRUE(c->generated);
  EXPECT_EQ(c->seed, 7u);
  EXPECT_EQ(c->Select(TaskFamily::kDoor, Split::kTrain).size(), 44u);
  EXPECT_EQ(c->Select(TaskFamily::kDoor, Split::kTest).size(), 12u);
  EXPECT_EQ(c->Select(TaskFamily::kDrawer, Split::kTrain).size(), 44u);
  EXPECT_EQ(c->Select(TaskFamily::kDrawer, Split::kTest).size(), 16u);
  EXPECT_EQ(c->Select(std::nullopt, std::nullopt).size(), 116u);
  for (const CatalogueObject* o : c->Select(TaskFamily::kDrawer, std::nullopt)) {
    EXPECT_EQ(o->object.joint_kind, JointKind::kPrismatic);
  }
  ASSERT_NE(c->Find("two_door_right_013"), nullptr);
  EXPECT_EQ(c->Find("two_door_right_013")->split, Split::kTest);
  EXPECT_EQ(c->Find("two_door_right_013")->object.target_link, "link_2");
  EXPECT_EQ(c->Find("nope"), nullptr);
}

TEST_F(DefaultCatalogueTest, SameSeedByteIdenticalDifferentSeedDiffers) {
  const std::string again = FreshDir("default_cat_again");
  ASSERT_TRUE(GenerateCatalogue(again, 7).ok());
  const auto a = testing::HashTree(*dir_);
  EXPECT_EQ(a.size(), testing::HashTree(again).size());
  EXPECT_EQ(a, testing::HashTree(again));
  // Regenerating into an existing catalogue directory replaces it.
  ASSERT_TRUE(GenerateCatalogue(again, 8).ok());
  EXPECT_NE(a, testing::HashTree(again));
  fs::remove_all(again);
}

TEST_F(DefaultCatalogueTest, ContentHashChangeIsReported) {
  const std::string copy = FreshDir("cat_copy");
  fs::copy(*dir_, copy, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  const std::string obj = copy + "/objects/one_door_left_000/textured_objs/link_1-door_panel.obj";
  auto bytes = ReadFileToString(obj);
  ASSERT_TRUE(bytes.ok());
  ASSERT_TRUE(WriteStringToFile(obj, *bytes + "# edited\n").ok());
  auto c = LoadCatalogue(copy);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->problems.size(), 1u);
  EXPECT_NE(c->problems[0].reason.find("content hash changed"), std::string::npos);
  EXPECT_EQ(c->objects.size(), 116u);
  fs::remove_all(copy);
}

// Counts per subcategory name of a selection.
std::map<std::string, int> PerSubcategory(const std::vector<const CatalogueObject*>& objs) {
  std::map<std::string, int> n;
  for (const CatalogueObject* o : objs) ++n[SubcategoryName(o->object.subcategory)];
  return n;
}

TEST_F(DefaultCatalogueTest, StratifiedSelectionCoversEverySubcategory) {
  absl::StatusOr<Catalogue> c = LoadCatalogue(*dir_);
  ASSERT_TRUE(c.ok()) << c.status();
  const auto doors = c->Select(TaskFamily::kDoor, Split::kTrain);
  // "first" is today's behaviour: one subcategory only.
  EXPECT_EQ(PerSubcategory(SelectUpTo(doors, 8, SelectMode::kFirst)),
            (std::map<std::string, int>{{"one_door_left", 8}}));
  EXPECT_EQ(PerSubcategory(SelectUpTo(doors, 8, SelectMode::kStratified)),
            (std::map<std::string, int>{{"one_door_left", 2}, {"one_door_right", 2}, {"two_door_left", 2},
                                        {"two_door_right", 2}}));
  // Not divisible: the earlier subcategories get the extra one.
  EXPECT_EQ(PerSubcategory(SelectUpTo(doors, 6, SelectMode::kStratified)),
            (std::map<std::string, int>{{"one_door_left", 2}, {"one_door_right", 2}, {"two_door_left", 1},
                                        {"two_door_right", 1}}));
  EXPECT_EQ(PerSubcategory(SelectUpTo(c->Select(TaskFamily::kDrawer, Split::kTest), 8, SelectMode::kStratified)),
            (std::map<std::string, int>{{"drawer_no_door", 4}, {"drawer_with_door", 4}}));
  // Catalogue order within the selection and within each subcategory.
  const auto strat = SelectUpTo(doors, 8, SelectMode::kStratified);
  EXPECT_EQ(strat[0]->object.id, doors[0]->object.id);
  EXPECT_EQ(strat[1]->object.id, doors[1]->object.id);
  EXPECT_EQ(SelectUpTo(doors, 0, SelectMode::kStratified).size(), doors.size());
  EXPECT_EQ(SelectUpTo(doors, 1000, SelectMode::kStratified).size(), doors.size());
  // Every door of the catalogue has a bar, a knob or no handle at all.
  std::map<std::string, int> kinds;
  for (const CatalogueObject* o : c->Select(TaskFamily::kDoor, std::nullopt)) {
    const std::string k = HandleKindOf(o->object);
    ++kinds[k];
    EXPECT_EQ(k == "none", !o->object.has_handle) << o->object.id;
  }
  EXPECT_EQ(kinds.count("other"), 0u);
  EXPECT_GT(kinds["horizontal_bar"], 0);
  EXPECT_GT(kinds["vertical_bar"], 0);
  EXPECT_GT(kinds["knob"], 0);
  // The kind read from the geometry is the one the generator recorded.
  for (const CatalogueObject* o : c->Select(std::nullopt, std::nullopt)) {
    std::ifstream in(o->object.asset_dir + "/e2eaff_object.json");
    ASSERT_TRUE(in) << o->object.asset_dir;
    const nlohmann::json j = nlohmann::json::parse(in);
    std::string recorded = "none";
    for (const auto& part : j["parameters"]["parts"]) {
      if (part.value("link", "") == o->object.target_link && part.contains("handle")) {
        recorded = part["handle"]["kind"].get<std::string>();
      }
    }
    EXPECT_EQ(HandleKindOf(o->object), recorded) << o->object.id;
  }
}

TEST(SelectUpToTest, UnevenSubcategoriesRoundRobinUntilFull) {
  // 5 of A, 1 of B, 2 of C (catalogue order A A B A C A C A): 6 taken =
  // rounds (A B C) (A C) (A).
  std::vector<CatalogueObject> store;
  const Subcategory A = Subcategory::kOneDoorLeft, B = Subcategory::kTwoDoorLeft, C = Subcategory::kOneDoorRight;
  for (Subcategory s : {A, A, B, A, C, A, C, A}) {
    CatalogueObject o;
    o.object.subcategory = s;
    o.object.id = absl::StrCat("o", store.size());
    store.push_back(o);
  }
  std::vector<const CatalogueObject*> all;
  for (const CatalogueObject& o : store) all.push_back(&o);
  std::vector<std::string> ids;
  for (const CatalogueObject* o : SelectUpTo(all, 6, SelectMode::kStratified)) ids.push_back(o->object.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"o0", "o1", "o2", "o3", "o4", "o6"}));
  EXPECT_EQ(ParseSelectMode("first").value(), SelectMode::kFirst);
  EXPECT_EQ(ParseSelectMode("stratified").value(), SelectMode::kStratified);
  EXPECT_FALSE(ParseSelectMode("random").ok());
}

TEST(CatalogueTest, RefusesNonEmptyForeignDirectoryAndBadIndex) {
  const std::string dir = FreshDir("foreign");
  ASSERT_TRUE(WriteStringToFile(dir + "/precious.txt", "keep me").ok());
  auto s = GenerateCatalogue(dir, 1);
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(fs::exists(dir + "/precious.txt"));
  auto none = LoadCatalogue(dir);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("split lists"), std::string::npos);
  ASSERT_TRUE(WriteStringToFile(dir + "/catalogue.json", R"({"format":"e2eaff_catalogue","version":1,"entries":[{"id":"a"}]})").ok());
  auto bad = LoadCatalogue(dir);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("entries[0].object_dir"), std::string::npos) << bad.status();
}

TEST(CatalogueTest, SpecFromJsonSmallCountsAndTextSplitLists) {
  auto spec = CatalogueSpec::FromJson({{"counts", {{"one_door_left", {{"train", 1}, {"test", 1}}},
                                                   {"one_door_right", {{"train", 0}, {"test", 0}}},
                                                   {"two_door_left", {{"train", 0}, {"test", 0}}},
                                                   {"two_door_right", {{"train", 0}, {"test", 0}}},
                                                   {"drawer_no_door", {{"train", 1}, {"test", 0}}},
                                                   {"drawer_with_door", {{"train", 0}, {"test", 0}}}}}});
  ASSERT_TRUE(spec.ok()) << spec.status();
  EXPECT_FALSE(CatalogueSpec::FromJson({{"countz", 1}}).ok());
  EXPECT_FALSE(CatalogueSpec::FromJson({{"counts", {{"one_door_left", {{"train", -1}}}}}}).ok());
  const std::string dir = FreshDir("small");
  auto s = GenerateCatalogue(dir, 3, *spec);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->entries.size(), 3u);
  // The same objects as a PartNet-Mobility-style directory with text split lists.
  const std::string pn = FreshDir("pn_lists");
  for (const CatalogueEntry& e : s->entries) fs::copy(e.object_dir, pn + "/" + e.id, fs::copy_options::recursive);
  ASSERT_TRUE(WriteStringToFile(pn + "/train.txt", "# train\none_door_left_000\ndrawer_no_door_000\n").ok());
  ASSERT_TRUE(WriteStringToFile(pn + "/test.txt", "one_door_left_001\n").ok());
  auto c = LoadCatalogue(pn);
  ASSERT_TRUE(c.ok()) << c.status();
  // Every target link becomes a task object (a drawer object may have several drawers).
  EXPECT_EQ(c->Select(TaskFamily::kDoor, Split::kTrain).size(), 1u);
  EXPECT_EQ(c->Select(TaskFamily::kDoor, Split::kTest).size(), 1u);
  EXPECT_GE(c->Select(TaskFamily::kDrawer, Split::kTrain).size(), 1u);
  EXPECT_FALSE(c->generated);
  ASSERT_TRUE(WriteStringToFile(pn + "/test.txt", "one_door_left_000\n").ok());
  auto dup = LoadCatalogue(pn);
  ASSERT_FALSE(dup.ok());
  EXPECT_NE(dup.status().message().find("listed twice"), std::string::npos);
}

}  // namespace
}  // namespace e2eaff::assets

namespace e2eaff::assets {
namespace {

TEST(ConfigFilesTest, ShippedConfigsParseToTheDefaults) {
  const char* src = std::getenv("E2EAFF_SOURCE_DIR");
  if (src == nullptr) src = E2EAFF_SOURCE_DIR_DEFAULT;
  auto spec_text = ReadFileToString(std::string(src) + "/configs/catalogue_default.json");
  ASSERT_TRUE(spec_text.ok());
  auto spec = CatalogueSpec::FromJson(nlohmann::json::parse(*spec_text));
  ASSERT_TRUE(spec.ok()) << spec.status();
  EXPECT_EQ(spec->counts, CatalogueSpec().counts);
  EXPECT_EQ(spec->generator.ToJson(), GeneratorConfig().ToJson());
  auto cloud_text = ReadFileToString(std::string(src) + "/configs/canonical_cloud.json");
  ASSERT_TRUE(cloud_text.ok());
  auto cloud = CanonicalCloudConfig::FromJson(nlohmann::json::parse(*cloud_text));
  ASSERT_TRUE(cloud.ok()) << cloud.status();
  EXPECT_EQ(cloud->ToJson(), CanonicalCloudConfig().ToJson());
}

}  // namespace
}  // namespace e2eaff::assets
