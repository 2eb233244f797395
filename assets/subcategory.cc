#include "assets/subcategory.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace e2eaff::assets {

std::string SubcategoryName(Subcategory s) {
  switch (s) {
    case Subcategory::kOneDoorLeft: return "one_door_left";
    case Subcategory::kOneDoorRight: return "one_door_right";
    case Subcategory::kTwoDoorLeft: return "two_door_left";
    case Subcategory::kTwoDoorRight: return "two_door_right";
    case Subcategory::kDrawerNoDoor: return "drawer_no_door";
    case Subcategory::kDrawerWithDoor: return "drawer_with_door";
    case Subcategory::kUnknown: return "unknown";
  }
  return "unknown";
}

absl::StatusOr<Subcategory> ParseSubcategory(absl::string_view name) {
  for (Subcategory s : kGeneratedSubcategories) {
    if (name == SubcategoryName(s)) return s;
  }
  if (name == "unknown") return Subcategory::kUnknown;
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown subcategory '", name,
      "' (expected one_door_left, one_door_right, two_door_left, "
      "two_door_right, drawer_no_door, drawer_with_door or unknown)"));
}

TaskFamily FamilyOf(Subcategory s) {
  return (s == Subcategory::kDrawerNoDoor || s == Subcategory::kDrawerWithDoor)
             ? TaskFamily::kDrawer
             : TaskFamily::kDoor;
}

TaskFamily FamilyOf(const TaskObject& t) {
  return t.joint_kind == JointKind::kPrismatic ? TaskFamily::kDrawer : TaskFamily::kDoor;
}

std::string FamilyName(TaskFamily f) { return f == TaskFamily::kDoor ? "door" : "drawer"; }

absl::StatusOr<TaskFamily> ParseFamily(absl::string_view name) {
  if (name == "door") return TaskFamily::kDoor;
  if (name == "drawer") return TaskFamily::kDrawer;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown task family '", name, "' (expected door or drawer)"));
}

std::string SplitName(Split s) { return s == Split::kTrain ? "train" : "test"; }

absl::StatusOr<Split> ParseSplit(absl::string_view name) {
  if (name == "train") return Split::kTrain;
  if (name == "test") return Split::kTest;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown split '", name, "' (expected train or test)"));
}

}  // namespace e2eaff::assets
