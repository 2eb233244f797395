// Names of the six generated StorageFurniture subcategories (method.md §9),
// task families and splits, and their string forms used in catalogue.json and
// on the command line. Pure functions, thread-safe.
#pragma once

#include <array>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "assets/task_object.h"

namespace e2eaff::assets {

// Door tasks (close_door, open_door) use kDoor objects; drawer tasks
// (push_drawer, pull_drawer) use kDrawer objects.
enum class TaskFamily { kDoor, kDrawer };

inline constexpr std::array<Subcategory, 6> kGeneratedSubcategories = {
    Subcategory::kOneDoorLeft,  Subcategory::kOneDoorRight,
    Subcategory::kTwoDoorLeft,  Subcategory::kTwoDoorRight,
    Subcategory::kDrawerNoDoor, Subcategory::kDrawerWithDoor};

// "one_door_left", "one_door_right", "two_door_left", "two_door_right",
// "drawer_no_door", "drawer_with_door", "unknown".
std::string SubcategoryName(Subcategory s);
absl::StatusOr<Subcategory> ParseSubcategory(absl::string_view name);

// Family of a generated subcategory (kUnknown has no family: kDoor returned;
// use the joint kind of the task object instead).
TaskFamily FamilyOf(Subcategory s);
TaskFamily FamilyOf(const TaskObject& t);  // from the joint kind
std::string FamilyName(TaskFamily f);      // "door" / "drawer"
absl::StatusOr<TaskFamily> ParseFamily(absl::string_view name);

std::string SplitName(Split s);  // "train" / "test"
absl::StatusOr<Split> ParseSplit(absl::string_view name);

}  // namespace e2eaff::assets
