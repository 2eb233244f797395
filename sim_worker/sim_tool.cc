// e2eaff-sim: run one episode with a scripted / random controller and write
// it to JSON; write the robot's URDF. (Rendering: see `render`.)
//
//   e2eaff-sim episode --task pull_drawer --builtin drawer_no_door
//                      --controller scripted --out ep.json
//   e2eaff-sim urdf --out panda.urdf
#include <cmath>
#include <fstream>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

#include "assets/partnet_loader.h"
#include "assets/robot_model.h"
#include "sim_worker/builtin_objects.h"
#include "sim_worker/controllers.h"
#include "sim_worker/episode.h"
#include "sim_worker/render.h"

namespace {

using namespace e2eaff;

absl::StatusOr<assets::Subcategory> ParseSubcategory(const std::string& s) {
  if (s == "one_door_left") return assets::Subcategory::kOneDoorLeft;
  if (s == "one_door_right") return assets::Subcategory::kOneDoorRight;
  if (s == "two_door_left") return assets::Subcategory::kTwoDoorLeft;
  if (s == "two_door_right") return assets::Subcategory::kTwoDoorRight;
  if (s == "drawer_no_door") return assets::Subcategory::kDrawerNoDoor;
  if (s == "drawer_with_door") return assets::Subcategory::kDrawerWithDoor;
  return absl::InvalidArgumentError("--builtin: unknown subcategory '" + s + "'");
}

int Fail(const absl::Status& s) {
  std::cerr << "e2eaff-sim: " << s << "\n";
  return 1;
}

}  // namespace

namespace {

// The same action every step: probes reach and placement ("does driving the
// base forward close this drawer?").
class ConstantController final : public sim::Controller {
 public:
  explicit ConstantController(std::vector<double> a) : a_(std::move(a)) {}
  std::vector<double> Act(const sim::Env&) override { return a_; }

 private:
  std::vector<double> a_;
};

absl::StatusOr<std::vector<double>> ParseConstantAction(const std::string& text, int dim) {
  std::vector<double> a;
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipWhitespace())) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v) || !std::isfinite(v) || v < -1 || v > 1) {
      return absl::InvalidArgumentError(absl::StrCat("--action: '", part, "' is not a number in [-1, 1]"));
    }
    a.push_back(v);
  }
  if (static_cast<int>(a.size()) != dim) {
    return absl::InvalidArgumentError(
        absl::StrCat("--action: ", a.size(), " values given, the action has ", dim));
  }
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"e2eaff simulator tool"};
  app.require_subcommand(1);

  auto* ep = app.add_subcommand("episode", "run one episode and write it as JSON");
  std::string task_name = "close_door", builtin = "", object_dir = "", link = "", controller = "scripted", script = "",
              mode = "", config_path = "", out = "episode.json";
  uint64_t seed = 1;
  ep->add_option("--task", task_name, "close_door | open_door | push_drawer | pull_drawer");
  ep->add_option("--object", object_dir, "object directory (PartNet-Mobility layout, generated or real)");
  ep->add_option("--link", link, "target link in --object (default: the first that fits the task)");
  ep->add_option("--builtin", builtin, "built-in cabinet subcategory (one_door_left, ..., drawer_with_door)");
  ep->add_option("--controller", controller, "scripted | random | zero | constant");
  std::string constant_action;
  ep->add_option("--action", constant_action,
                 "constant controller: comma-separated action (action_dim values in [-1, 1])");
  ep->add_option("--script", script, "push | grasp_pull | hook_pull (default by task)");
  ep->add_option("--mode", mode, "joint | end_effector (scripted needs end_effector)");
  ep->add_option("--config", config_path, "EnvConfig JSON (overrides the task defaults)");
  ep->add_option("--seed", seed, "seed");
  ep->add_option("--out", out, "output JSON");

  auto* ur = app.add_subcommand("urdf", "write the robot URDF");
  std::string urdf_out = "panda.urdf";
  ur->add_option("--out", urdf_out, "output path");

  auto* cf = app.add_subcommand("config", "print the default EnvConfig JSON of a task");
  std::string cfg_task = "close_door";
  cf->add_option("--task", cfg_task, "task");

  auto* rd = app.add_subcommand("render", "render an episode JSON to PNG frames");
  std::string ep_in, frames_dir = "frames";
  sim::RenderOptions ropt;
  rd->add_option("episode", ep_in, "episode JSON")->required();
  rd->add_option("--out", frames_dir, "output folder");
  rd->add_option("--every", ropt.every, "render every n-th step");
  rd->add_option("--width", ropt.width);
  rd->add_option("--height", ropt.height);

  CLI11_PARSE(app, argc, argv);

  if (*ur) {
    std::ofstream f(urdf_out);
    f << assets::PandaUrdf(assets::MakePandaModel());
    if (!f) return Fail(absl::InternalError(urdf_out + ": write failed"));
    std::cout << "wrote " << urdf_out << "\n";
    return 0;
  }
  if (*cf) {
    auto t = sim::ParseTask(cfg_task);
    if (!t.ok()) return Fail(t.status());
    std::cout << sim::EnvConfig::Defaults(*t).ToJson().dump(2) << "\n";
    return 0;
  }
  if (*rd) {
    auto n = sim::RenderEpisodeFile(ep_in, frames_dir, ropt);
    if (!n.ok()) return Fail(n.status());
    std::cout << "wrote " << *n << " frames to " << frames_dir << "\n";
    return 0;
  }

  auto task = sim::ParseTask(task_name);
  if (!task.ok()) return Fail(task.status());
  sim::EnvConfig cfg = sim::EnvConfig::Defaults(*task);
  if (!config_path.empty()) {
    std::ifstream f(config_path);
    if (!f) return Fail(absl::NotFoundError(config_path + ": cannot open"));
    nlohmann::json j = nlohmann::json::parse(f, nullptr, false);
    if (j.is_discarded()) return Fail(absl::InvalidArgumentError(config_path + ": not JSON"));
    auto c = sim::EnvConfig::FromJson(j);
    if (!c.ok()) return Fail(c.status());
    cfg = *c;
  }
  if (controller == "scripted") cfg.control.mode = sim::ControlMode::kEndEffector;
  if (mode == "joint") cfg.control.mode = sim::ControlMode::kJoint;
  if (mode == "end_effector") cfg.control.mode = sim::ControlMode::kEndEffector;

  std::shared_ptr<assets::TaskObject> object;
  if (!object_dir.empty()) {
    assets::LoaderOptions lo;
    lo.only_link = link;
    auto loaded = assets::LoadPartNetObject(object_dir, lo);
    if (!loaded.ok()) return Fail(loaded.status());
    for (const auto& o : loaded->objects) {
      const bool door = o.joint_kind == assets::JointKind::kRevolute;
      if (door == sim::IsDoorTask(*task)) {
        object = std::make_shared<assets::TaskObject>(o);
        break;
      }
    }
    if (!object) return Fail(absl::NotFoundError(object_dir + ": no target link fits task " + task_name));
  } else {
    if (builtin.empty()) builtin = sim::IsDoorTask(*task) ? "one_door_left" : "drawer_no_door";
    auto sub = ParseSubcategory(builtin);
    if (!sub.ok()) return Fail(sub.status());
    object = sim::MakeBuiltinCabinet(*sub);
  }

  auto env = sim::Env::Create(object, cfg, seed);
  if (!env.ok()) return Fail(env.status());
  std::unique_ptr<sim::Controller> ctl;
  if (controller == "scripted") {
    sim::Script s = sim::DefaultScript(*task);
    if (!script.empty()) {
      auto p = sim::ParseScript(script);
      if (!p.ok()) return Fail(p.status());
      s = *p;
    }
    ctl = sim::MakeScriptedController(s);
  } else if (controller == "random") {
    ctl = sim::MakeRandomController(seed);
  } else if (controller == "zero") {
    ctl = sim::MakeRandomController(seed, 0.0);
  } else if (controller == "constant") {
    auto a = ParseConstantAction(constant_action, (*env)->action_dim());
    if (!a.ok()) return Fail(a.status());
    ctl = std::make_unique<ConstantController>(*std::move(a));
  } else {
    return Fail(absl::InvalidArgumentError("--controller: scripted | random | zero | constant"));
  }
  auto rec = sim::RunEpisode(**env, *ctl, seed);
  if (!rec.ok()) return Fail(rec.status());
  if (absl::Status s = sim::WriteEpisode(*rec, out); !s.ok()) return Fail(s);
  const auto& last = rec->steps.back().result;
  std::cout << "task " << rec->task << " object " << rec->object_id << " steps "
            << rec->steps.size() - 1 << " final q " << last.obs.q << " success_any "
            << rec->success_any << " final_success " << last.success << " max_penetration_m "
            << rec->max_penetration_m << " -> " << out << "\n";
  return 0;
}
