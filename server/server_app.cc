#include "server/server_app.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <thread>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "assets/canonical_cloud.h"
#include "assets/catalogue.h"
#include "assets/robot_model.h"
#include "assets/subcategory.h"
#include "learner/checkpoint_file.h"
#include "learner/config.h"
#include "learner/trainer.h"
#include "rpc/credentials.h"
#include "rpc/stop_signals.h"
#include "server/admin_service.h"
#include "server/affordance_service.h"
#include "server/asset_store.h"
#include "server/eval_metrics.h"
#include "server/evaluation_backend.h"
#include "server/learner_service.h"
#include "server/http_dashboard.h"
#include "server/metrics_log.h"
#include "server/metrics_series.h"
#include "server/server_metrics.h"
#include "server/query_batcher.h"
#include "server/rollout_hub.h"
#include "server/run_config.h"
#include "server/trainer_backend.h"
#include "server/worker_supervisor.h"
#include "sim_worker/config.h"

namespace e2eaff::server {

namespace fs = std::filesystem;

namespace {

constexpr int kExitBadInput = 2;
constexpr int kExitFailure = 1;

int Fail(int code, const absl::Status& st) {
  std::cerr << "e2eaff-server: " << st.message() << "\n";
  return code;
}

assets::TaskFamily FamilyOfTask(v1::Task task) {
  return (task == v1::TASK_CLOSE_DOOR || task == v1::TASK_OPEN_DOOR) ? assets::TaskFamily::kDoor
                                                                      : assets::TaskFamily::kDrawer;
}

absl::StatusOr<assets::Catalogue> LoadOrGenerateCatalogue(const RunConfig& cfg) {
  if (!fs::exists(fs::path(cfg.catalogue_dir) / "catalogue.json") &&
      !fs::exists(fs::path(cfg.catalogue_dir) / "splits.json") &&
      !fs::exists(fs::path(cfg.catalogue_dir) / "train.txt")) {
    std::cerr << "[server] no catalogue at " << cfg.catalogue_dir << ": generating (seed "
              << cfg.catalogue_seed << ")\n";
    auto gen = assets::GenerateCatalogue(cfg.catalogue_dir, cfg.catalogue_seed, {},
                                         [](int done, int total, const std::string&) {
                                           if (done == total || done % 20 == 0) {
                                             std::cerr << "[server]   generated " << done << "/"
                                                       << total << " objects\n";
                                           }
                                         });
    if (!gen.ok()) return gen.status();
  }
  auto cat = assets::LoadCatalogue(cfg.catalogue_dir);
  if (!cat.ok()) return cat.status();
  for (const auto& p : cat->problems) {
    std::cerr << "[server] catalogue: skipped " << p.object_dir << ": " << p.reason << "\n";
  }
  return cat;
}

// Everything one run needs about its objects, in object-index order. A
// multi-task run lists each task's objects in turn (the same door can appear
// for close_door and for open_door: two objects of the run).
struct RunObjects {
  std::vector<const assets::CatalogueObject*> objects;
  std::vector<v1::Task> tasks;  // the task of object i
  std::vector<learner::ObjectInfo> infos;
  std::vector<std::string> hashes;
};

// The objects of one task under the run's split rules.
absl::StatusOr<std::vector<const assets::CatalogueObject*>> SelectTaskObjects(const RunConfig& cfg, v1::Task task,
                                                                               const assets::Catalogue& cat) {
  std::vector<const assets::CatalogueObject*> out;
  auto mode = assets::ParseSelectMode(cfg.select);
  if (!mode.ok()) return absl::InvalidArgumentError(absl::StrCat("catalogue.select: ", mode.status().message()));
  if (cfg.train_split == "train+test") {
    // The oracle's objects: max_objects of each split.
    for (assets::Split sp : {assets::Split::kTrain, assets::Split::kTest}) {
      auto part = assets::SelectUpTo(cat.Select(FamilyOfTask(task), sp), cfg.max_objects, *mode);
      out.insert(out.end(), part.begin(), part.end());
    }
  } else {
    std::optional<assets::Split> split;
    if (cfg.train_split != "all") {
      auto s = assets::ParseSplit(cfg.train_split);
      if (!s.ok()) return s.status();
      split = *s;
    }
    out = assets::SelectUpTo(cat.Select(FamilyOfTask(task), split), cfg.max_objects, *mode);
  }
  if (out.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("catalogue '", cfg.catalogue_dir, "' has no ",
                                                   assets::FamilyName(FamilyOfTask(task)), " objects in split '",
                                                   cfg.train_split, "'"));
  }
  return out;
}

absl::StatusOr<RunObjects> SelectObjects(const RunConfig& cfg, const assets::Catalogue& cat) {
  RunObjects run;
  for (v1::Task task : cfg.tasks) {
    auto part = SelectTaskObjects(cfg, task, cat);
    if (!part.ok()) return part.status();
    run.objects.insert(run.objects.end(), part->begin(), part->end());
    run.tasks.insert(run.tasks.end(), part->size(), task);
  }
  auto cloud_cfg = assets::CanonicalCloudConfig::FromJson(cfg.clouds);
  if (!cloud_cfg.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("clouds: ", cloud_cfg.status().message()));
  }
  const std::string cache = (fs::path(cfg.catalogue_dir) / ".clouds").string();
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < run.objects.size(); ++i) {
    const assets::TaskObject& obj = run.objects[i]->object;
    assets::CloudCacheStatus cs;
    auto cloud = assets::GetCanonicalCloud(obj, *cloud_cfg, cache, &cs);
    if (!cloud.ok()) {
      return absl::Status(cloud.status().code(),
                          absl::StrCat("canonical cloud of ", obj.id, ": ", cloud.status().message()));
    }
    if (!cs.hit) {
      std::cerr << absl::StrFormat("[server] canonical cloud %zu/%zu (%s) built\n", i + 1,
                                   run.objects.size(), obj.id);
    }
    learner::ObjectInfo info;
    info.id = obj.id;
    info.cloud = std::move(*cloud);
    info.part_in_object_closed = obj.PartInObject(0.0).cast<float>();
    info.has_handle = obj.has_handle;
    info.task_index = std::max(0, static_cast<int>(run.tasks[i]) - 1);  // one-hot of variant.multi_task
    info.family = FamilyOfTask(run.tasks[i]) == assets::TaskFamily::kDoor ? learner::Family::kDoor
                                                                           : learner::Family::kDrawer;
    run.infos.push_back(std::move(info));
    // With several tasks the same object can appear twice: the task keeps a
    // resumed checkpoint's per-object state on the right copy.
    run.hashes.push_back(cfg.tasks.size() > 1 ? absl::StrCat(TaskName(run.tasks[i]), ":", obj.id, "=", obj.content_hash)
                                              : absl::StrCat(obj.id, "=", obj.content_hash));
  }
  std::cerr << absl::StrFormat("[server] %zu objects ready in %.1f s\n", run.objects.size(),
                               std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return run;
}

// What the learner's success rates count (learner::CpTrainingConfig::success_signal).
const char* SuccessSignalLabel(const std::string& signal) {
  if (signal == "any_step") return "any-step";
  if (signal == "moved") return "part-moved-or-success";
  return "final-step";
}

// Multi-task runs: the mean success EMA of each task's objects.
nlohmann::json SuccessByTask(const RunObjects& run, const learner::Trainer& trainer, std::mutex& trainer_mu) {
  std::vector<float> rates;
  {
    std::lock_guard<std::mutex> lock(trainer_mu);
    rates = trainer.ObjectSuccessRates();
  }
  std::map<v1::Task, std::pair<double, int>> sums;
  for (size_t i = 0; i < run.tasks.size() && i < rates.size(); ++i) {
    sums[run.tasks[i]].first += rates[i];
    sums[run.tasks[i]].second += 1;
  }
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [t, s] : sums) out[TaskName(t)] = s.first / s.second;
  return out;
}

learner::FingerClouds FingerCloudsOf(const assets::RobotModel& robot) {
  learner::FingerClouds f;
  for (const auto& p : robot.finger_cloud[0]) f.finger1.push_back(p.cast<float>());
  for (const auto& p : robot.finger_cloud[1]) f.finger2.push_back(p.cast<float>());
  return f;
}

std::string DefaultWorkerBinary(const std::string& self) {
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) exe = fs::absolute(self);
  // build/server/e2eaff-server -> build/sim_worker/sim_worker; installed: bin/sim_worker.
  for (const fs::path& candidate : {exe.parent_path() / "sim_worker",
                                    exe.parent_path().parent_path() / "sim_worker" / "sim_worker"}) {
    if (fs::exists(candidate)) return candidate.string();
  }
  return (exe.parent_path() / "sim_worker").string();
}

// Drives the evaluation through the hub, then writes eval_<split>.json and
// maps_<split>.json into the run directory and prints the table. Returns the
// exit code; `publish` gets the result (or the error) either way.
int RunEvaluation(const ServerFlags& flags, const RunConfig& cfg, const RunObjects& run, learner::Trainer* trainer,
                  std::mutex* trainer_mu, RolloutHub* hub, EvaluationBackend* backend,
                  std::chrono::steady_clock::time_point started, std::atomic<bool>& stop_requested,
                  const std::function<void(absl::Status, EvalResult)>& publish) {
  const auto t0 = std::chrono::steady_clock::now();
  absl::Status st = hub->Run([&](const nlohmann::json& row) {
    std::cerr << "[server] evaluation: " << row.dump() << "\n";
    return !backend->complete() && !stop_requested.load();
  });
  hub->RequestStop("evaluation finished");
  if (st.ok() && !backend->complete()) st = absl::AbortedError("the evaluation was stopped before it finished");
  EvalResult result = backend->Result();
  for (ObjectEvalResult& o : result.objects) {
    for (const auto* c : run.objects) {
      if (c->object.id != o.object_id) continue;
      o.subcategory = assets::SubcategoryName(c->object.subcategory);
      o.handle_kind = assets::HandleKindOf(c->object);
    }
  }
  FinalizeEvalResult(&result);  // the per-subcategory and per-handle rates need the names
  result.task = cfg.task_name;
  result.split = flags.eval_split;
  result.replicas = flags.eval_replicas;
  result.seed = flags.eval_seed != 0 ? flags.eval_seed : cfg.seed + 0x5EEDull;
  result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.env_steps = hub->Snapshot().env_steps;
  if (!st.ok()) {
    std::cerr << "[server] evaluation failed: " << st.message() << "\n";
    publish(st, result);
    return kExitFailure;
  }
  const fs::path out = fs::path(flags.run_dir) / ("eval_" + flags.eval_split + ".json");
  std::ofstream(out) << EvalResultToJson(result).dump(2) << "\n";
  // The evaluated objects' affordance maps (object frame, closed state), for figures.
  nlohmann::json maps = {{"task", cfg.task_name}, {"split", flags.eval_split}, {"checkpoint", result.checkpoint},
                         {"objects", nlohmann::json::array()}};
  {
    std::lock_guard<std::mutex> lock(*trainer_mu);
    for (size_t i = 0; i < run.objects.size(); ++i) {
      auto pts = trainer->ObjectPoints(static_cast<int>(i));
      auto map = trainer->ObjectMap(static_cast<int>(i));
      if (!pts.ok() || !map.ok()) continue;
      nlohmann::json xyz = nlohmann::json::array();
      for (const auto& p : pts->closed_in_object) {
        xyz.push_back(std::round(p.x() * 1e4) / 1e4);
        xyz.push_back(std::round(p.y() * 1e4) / 1e4);
        xyz.push_back(std::round(p.z() * 1e4) / 1e4);
      }
      nlohmann::json sc = nlohmann::json::array();
      for (float v : *map) sc.push_back(std::round(v * 1e4) / 1e4);
      maps["objects"].push_back({{"object_id", run.objects[i]->object.id}, {"points", xyz},
                                 {"on_target", pts->on_target}, {"scores", sc}});
    }
  }
  std::ofstream(fs::path(flags.run_dir) / ("maps_" + flags.eval_split + ".json")) << maps.dump() << "\n";
  std::cout << FormatEvalTable(result) << std::flush;
  std::cerr << absl::StrFormat("[server] evaluation finished in %.1f s (%lld env steps): %s\n", result.wall_seconds,
                               static_cast<long long>(result.env_steps), out.string());
  (void)started;
  publish(absl::OkStatus(), result);
  return 0;
}

// ---- serve-only mode (--serve CHECKPOINT)

// What a checkpoint (read into `sec`) says about the run that wrote it: its
// learner configuration (section "config", LearnerConfig::ToJson: every
// field). The catalogue and clouds settings are not in it (they live in the
// run's config.json, or in a policy-only export's embedded copy).
absl::StatusOr<nlohmann::json> CheckpointLearnerConfig(const learner::Sections& sec, const std::string& path,
                                                       const std::string& flag) {
  auto it = sec.find("config");
  if (it == sec.end()) {
    return absl::DataLossError(absl::StrCat(flag, ": ", path, ": no \"config\" section (not a training checkpoint)"));
  }
  nlohmann::json j = nlohmann::json::parse(it->second, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("task") || !j["task"].is_string()) {
    return absl::DataLossError(absl::StrCat(flag, ": ", path, ": its \"config\" section is not a learner configuration"));
  }
  return j;
}

// The settings a checkpoint may be loaded with that differ from the ones it
// was written with (the exclusions of Trainer::CheckCheckpoint): placement,
// threads, retention, PPO chunking.
bool MayDifferOnLoad(const std::string& section, const std::string& key) {
  if (section.empty()) return key == "threads" || key == "device" || key == "checkpoint";
  return section == "ppo" && (key == "act_chunk" || key == "micro_batch");
}

// The learner configuration a served checkpoint runs with: the checkpoint's
// own, with only the settings that may differ on load taken from the run
// configuration's learner section. *ignored lists the learner sections the
// run configuration sets differently (they do not apply to a served model).
absl::StatusOr<nlohmann::json> ServeLearnerJson(const nlohmann::json& ckpt, const nlohmann::json& run_learner,
                                                uint64_t run_seed, int default_threads,
                                                std::vector<std::string>* ignored) {
  nlohmann::json out = ckpt;
  out["threads"] = run_learner.value("threads", nlohmann::json(default_threads));
  for (const char* k : {"device", "checkpoint"}) {
    if (run_learner.contains(k)) out[k] = run_learner[k];
  }
  if (run_learner.contains("ppo") && run_learner["ppo"].is_object() && out["ppo"].is_object()) {
    for (const char* k : {"act_chunk", "micro_batch"}) {
      if (run_learner["ppo"].contains(k)) out["ppo"][k] = run_learner["ppo"][k];
    }
  }
  // What the run configuration alone would have built, to name what it sets
  // differently (a bad value there is still an error).
  nlohmann::json given = run_learner;
  given["task"] = ckpt["task"];
  if (!given.contains("seed")) given["seed"] = run_seed;
  auto resolved = learner::LearnerConfig::FromJson(given);
  if (!resolved.ok()) return absl::InvalidArgumentError(absl::StrCat("learner: ", resolved.status().message()));
  const nlohmann::json mine = resolved->ToJson();
  for (auto it = ckpt.begin(); it != ckpt.end(); ++it) {
    if (MayDifferOnLoad("", it.key()) || it.key() == "seed") continue;
    nlohmann::json a = it.value(), b = mine.value(it.key(), nlohmann::json());
    if (a.is_object() && b.is_object()) {
      for (auto* j : {&a, &b}) {
        for (auto kt = j->begin(); kt != j->end();) {
          kt = MayDifferOnLoad(it.key(), kt.key()) ? j->erase(kt) : std::next(kt);
        }
      }
    }
    if (a != b) ignored->push_back(absl::StrCat("learner.", it.key()));
  }
  return out;
}

// The run's sim section on the method's defaults for its task, as the JSON
// every worker receives (sim::EnvConfig::ToJson, all fields).
absl::StatusOr<nlohmann::json> ResolveEnvConfig(const RunConfig& cfg, v1::Task task) {
  nlohmann::json sim_json = cfg.sim;
  if (sim_json.contains("task") && !sim_json["task"].is_object()) {
    return absl::InvalidArgumentError("sim.task: must be an object");
  }
  sim_json["task"]["task"] = TaskName(task);  // the run's task wins, as in the workers
  auto env_cfg = sim::EnvConfig::FromJson(sim_json);
  if (!env_cfg.ok()) return absl::InvalidArgumentError(absl::StrCat("sim: ", env_cfg.status().message()));
  return env_cfg->ToJson();
}

// --verify-checkpoint's one JSON line: what a resume from `path` starts with.
void PrintCheckpointState(const learner::Trainer& trainer, const RunObjects& run, const std::string& path) {
  const std::vector<float> rates = trainer.ObjectSuccessRates();
  const std::vector<learner::BufferFill> fill = trainer.ObjectBufferFill();
  nlohmann::json j = {{"checkpoint", path},
                      {"iteration", trainer.iteration()},
                      {"env_steps", trainer.env_steps()},
                      {"policy_version", trainer.policy_version()},
                      {"model_version", trainer.model_version()}};
  j["objects"] = nlohmann::json::array();
  for (size_t i = 0; i < run.objects.size(); ++i) {
    j["objects"].push_back({{"id", run.objects[i]->object.id},
                            {"success_rate", i < rates.size() ? rates[i] : 0.f},
                            {"buffer_fill", i < fill.size() ? fill[i].records : 0},
                            {"buffer_capacity", i < fill.size() ? fill[i].capacity : 0}});
  }
  std::cout << j.dump() << std::endl;
}

}  // namespace

int RunServer(const ServerFlags& flags) {
  // ---- configuration
  nlohmann::json doc = nlohmann::json::object();
  const bool serve_mode = !flags.serve_checkpoint.empty();
  std::string config_path = flags.config_path;
  nlohmann::json serve_ckpt_learner;
  // A policy-only export carries its run's config.json (and env specs).
  std::map<std::string, std::string> embedded;
  bool policy_only = false;
  const std::string serve_flag = flags.verify_only ? "--verify-checkpoint" : "--serve";
  if (serve_mode) {
    auto sec = learner::ReadCheckpointFile(flags.serve_checkpoint);
    if (!sec.ok()) {
      return Fail(kExitBadInput, absl::Status(sec.status().code(), absl::StrCat(serve_flag, ": ", sec.status().message())));
    }
    embedded = learner::EmbeddedRunFiles(*sec);
    const nlohmann::json meta =
        sec->count("meta") ? nlohmann::json::parse(sec->at("meta"), nullptr, false) : nlohmann::json();
    policy_only = meta.is_object() && meta.value("policy_only", false);
    auto ck = CheckpointLearnerConfig(*sec, flags.serve_checkpoint, serve_flag);
    if (!ck.ok()) return Fail(kExitBadInput, ck.status());
    serve_ckpt_learner = std::move(*ck);
    if (config_path.empty() && embedded.count("config.json")) {
      std::cerr << "[server] " << serve_flag << ": run configuration embedded in " << flags.serve_checkpoint << "\n";
    } else if (config_path.empty()) {
      // The checkpoint holds the learner configuration but not the catalogue
      // and clouds its objects' maps were computed on: those come from the
      // run's config.json, which a training server writes beside
      // checkpoints/ (RUN/checkpoints/ckpt-N.e2ck -> RUN/config.json).
      const fs::path beside = fs::path(flags.serve_checkpoint).parent_path().parent_path() / "config.json";
      if (!fs::exists(beside)) {
        return Fail(kExitBadInput,
                    absl::InvalidArgumentError(absl::StrCat(
                        serve_flag, " ", flags.serve_checkpoint, ": no run configuration: ", beside.string(),
                        " does not exist and no --config was given. The checkpoint holds its learner "
                        "configuration but not the run's catalogue and clouds settings; give the training "
                        "run's configuration with --config RUN/config.json")));
      }
      config_path = beside.string();
      std::cerr << "[server] " << serve_flag << ": run configuration from " << config_path << "\n";
    }
  }
  if (!serve_mode && config_path.empty() && !flags.evaluate_checkpoint.empty()) {
    if (auto sec = learner::ReadCheckpointFile(flags.evaluate_checkpoint); sec.ok()) {
      embedded = learner::EmbeddedRunFiles(*sec);  // (a bad file is reported by LoadPolicy)
    }
  }
  if (!config_path.empty()) {
    auto read = ReadJsonFile(config_path);
    if (!read.ok()) return Fail(kExitBadInput, read.status());
    doc = *read;
  } else if (embedded.count("config.json")) {
    doc = nlohmann::json::parse(embedded.at("config.json"), nullptr, false);
    if (!doc.is_object()) {
      return Fail(kExitBadInput, absl::DataLossError("the checkpoint's embedded run configuration is not a JSON object"));
    }
    // An evaluation runs the physics the policy was trained in (the
    // embedded env spec of the run's task; --set sim.* still applies after).
    if (!flags.evaluate_checkpoint.empty() && embedded.count("env_config.json") && !doc.contains("tasks")) {
      nlohmann::json env = nlohmann::json::parse(embedded.at("env_config.json"), nullptr, false);
      if (!env.is_object()) return Fail(kExitBadInput, absl::DataLossError("the embedded env_config is not a JSON object"));
      doc["sim"] = env;
    }
    std::cerr << "[server] run configuration embedded in the checkpoint\n";
  }
  for (const auto& o : flags.overrides) {
    if (auto st = ApplyOverride(doc, o); !st.ok()) return Fail(kExitBadInput, st);
  }
  auto cfg_or = RunConfigFromJson(doc);
  if (!cfg_or.ok()) return Fail(kExitBadInput, cfg_or.status());
  RunConfig cfg = std::move(*cfg_or);
  if (!flags.listen.empty()) cfg.listen = flags.listen;
  const bool eval_mode = !flags.evaluate_checkpoint.empty() || !flags.evaluate_policy.empty();
  // The learner's per-task defaults come from one task; a multi-task run
  // takes its first, so evaluating any of its tasks rebuilds the same learner.
  const std::string learner_task = cfg.tasks.size() > 1 ? TaskName(cfg.tasks.front()) : cfg.task_name;
  if (eval_mode) {
    if (!flags.evaluate_checkpoint.empty() && !flags.evaluate_policy.empty()) {
      return Fail(kExitBadInput, absl::InvalidArgumentError("--evaluate and --evaluate-policy exclude each other"));
    }
    if (flags.eval_split != "train" && flags.eval_split != "test") {
      return Fail(kExitBadInput, absl::InvalidArgumentError("--split must be train or test"));
    }
    if (flags.eval_rounds < 1 || flags.eval_replicas < 1 || flags.eval_replicas > 1024) {
      return Fail(kExitBadInput, absl::InvalidArgumentError("--rounds must be >= 1 and --replicas in [1, 1024]"));
    }
    cfg.train_split = flags.eval_split;
    cfg.replicas = flags.eval_replicas;
    cfg.tasks = {cfg.task};  // a multi-task policy is evaluated one task at a time
  }
  // The environment spec is validated and resolved here: a bad `sim` section
  // fails at start instead of in every worker, and the workers get every
  // field, so all of them run the same physics whatever their build's defaults.
  std::map<v1::Task, nlohmann::json> env_configs;
  for (v1::Task t : cfg.tasks) {
    auto resolved = ResolveEnvConfig(cfg, t);
    if (!resolved.ok()) return Fail(kExitBadInput, resolved.status());
    // Evaluation starts every episode as the method does (docs/EVALUATION.md),
    // whatever the training run's demonstration starts.
    if (eval_mode && (*resolved)["reset"].value("demo_start_share", 0.0) > 0) {
      std::cerr << "[server] evaluation: sim.reset.demo_start_share set to 0 (episodes start from the method's reset)\n";
      (*resolved)["reset"]["demo_start_share"] = 0.0;
    }
    if (eval_mode && (*resolved)["reset"].value("stagger_first_episode", false)) {
      std::cerr << "[server] evaluation: sim.reset.stagger_first_episode set to false (full-length episodes)\n";
      (*resolved)["reset"]["stagger_first_episode"] = false;
    }
    env_configs[t] = std::move(*resolved);
  }
  const nlohmann::json* env_config_json = &env_configs.at(cfg.task);
  std::string token;
  if (!flags.token_file.empty()) {
    auto t = rpc::ReadTokenFile(flags.token_file);
    if (!t.ok()) return Fail(kExitBadInput, t.status());
    token = *t;
  }
  nlohmann::json learner_json = cfg.learner;
  learner_json["task"] = learner_task;
  if (!learner_json.contains("seed")) learner_json["seed"] = cfg.seed;
  if (!learner_json.contains("threads")) learner_json["threads"] = cfg.learner_threads;
  if (serve_mode) {
    const std::string ckpt_task = serve_ckpt_learner["task"].get<std::string>();
    if (ckpt_task != learner_task) {
      return Fail(kExitBadInput, absl::InvalidArgumentError(absl::StrCat(
                                     "--serve ", flags.serve_checkpoint, ": the checkpoint was trained for task ",
                                     ckpt_task, ", the run configuration's task is ", learner_task)));
    }
    std::vector<std::string> ignored;
    auto served = ServeLearnerJson(serve_ckpt_learner, cfg.learner, cfg.seed, cfg.learner_threads, &ignored);
    if (!served.ok()) return Fail(kExitBadInput, served.status());
    learner_json = std::move(*served);
    if (!ignored.empty()) {
      std::cerr << "[server] --serve: the learner configuration is the checkpoint's; the run configuration's "
                << absl::StrJoin(ignored, ", ") << " differ and do not apply\n";
    }
  }
  auto lcfg = learner::LearnerConfig::FromJson(learner_json);
  if (!lcfg.ok()) {
    return Fail(kExitBadInput, absl::InvalidArgumentError(absl::StrCat("learner: ", lcfg.status().message())));
  }
  // The server writes the checkpoints (server.checkpoint_every), so its
  // retention is the one that applies; it was parsed and then ignored, the
  // trainer pruning to learner.checkpoint.keep_last (5) instead. Retention
  // may differ on resume (Trainer::Load does not compare it).
  lcfg->checkpoint.keep_last = cfg.keep_checkpoints;
  // The scripted warm start and the scripted evaluation policy need the
  // scripts' control mode.
  if ((!eval_mode && lcfg->variant.warm_start_iterations > 0) || flags.evaluate_policy == "script") {
    for (const auto& [t, env] : env_configs) {
      if (env["control"].value("mode", std::string()) != "end_effector") {
        return Fail(kExitBadInput,
                    absl::InvalidArgumentError(
                        "learner.variant.warm_start_iterations > 0 and --evaluate-policy script need "
                        "sim.control.mode=end_effector (the scripted controllers act in that mode)"));
      }
    }
  }
  // The progress input is the step counter over the episode's length: a
  // different divisor would silently feed the policy another clock.
  if (const int steps = lcfg->observation.episode_progress_steps; steps > 0 && flags.serve_checkpoint.empty()) {
    for (const auto& [t, env] : env_configs) {
      const int length = env["task"].value("episode_length", 0);
      if (length != steps) {
        return Fail(kExitBadInput, absl::InvalidArgumentError(absl::StrCat(
                                       "learner.observation.episode_progress_steps = ", steps,
                                       " must equal sim.task.episode_length (", length, " for ", TaskName(t), ")")));
      }
    }
  }
  if (cfg.tasks.size() > 1 && (!lcfg->variant.multi_task || lcfg->CpEnabled())) {
    // One policy over several tasks needs the task id in its state, and the
    // CP, its buffers and the affordance queries are per task.
    return Fail(kExitBadInput, absl::InvalidArgumentError(
                                   "tasks: a run over more than one task needs learner.variant.multi_task=true "
                                   "and learner.variant.mode=no_cp (multi-task PPO)"));
  }
  std::error_code ec;
  fs::create_directories(flags.run_dir, ec);
  if (ec) return Fail(kExitBadInput, absl::InvalidArgumentError(absl::StrCat("cannot create run dir '", flags.run_dir, "': ", ec.message())));
  const std::string ckpt_dir = (fs::path(flags.run_dir) / "checkpoints").string();
  std::ofstream(fs::path(flags.run_dir) / (eval_mode ? "eval_config.json" : "config.json")) << cfg.raw.dump(2) << "\n";
  std::ofstream(fs::path(flags.run_dir) / (eval_mode ? "eval_env_config.json" : "env_config.json"))
      << env_config_json->dump(2) << "\n";
  for (const auto& [t, j] : env_configs) {
    if (t != cfg.task) std::ofstream(fs::path(flags.run_dir) / ("env_config_" + TaskName(t) + ".json")) << j.dump(2) << "\n";
  }

  // ---- objects and learner
  auto cat = LoadOrGenerateCatalogue(cfg);
  if (!cat.ok()) return Fail(kExitBadInput, cat.status());
  auto run = SelectObjects(cfg, *cat);
  if (!run.ok()) return Fail(kExitBadInput, run.status());
  {
    // Which subcategories the run covers (catalogue.select decides).
    std::map<std::string, int> per_sub;
    for (const auto* o : run->objects) ++per_sub[assets::SubcategoryName(o->object.subcategory)];
    std::string line;
    for (const auto& [name, n] : per_sub) absl::StrAppend(&line, line.empty() ? "" : ", ", name, " ", n);
    std::cerr << "[server] " << run->objects.size() << " objects (catalogue.select " << cfg.select << "): " << line
              << "\n";
  }
  const assets::RobotModel robot = assets::MakePandaModel();
  auto trainer_or = learner::Trainer::Create(*lcfg, run->infos, FingerCloudsOf(robot), run->hashes);
  if (!trainer_or.ok()) return Fail(kExitFailure, trainer_or.status());
  std::unique_ptr<learner::Trainer> trainer = std::move(*trainer_or);
  const std::string resume_from = flags.serve_checkpoint;
  if (!flags.evaluate_checkpoint.empty()) {
    if (auto st = trainer->LoadPolicy(flags.evaluate_checkpoint); !st.ok()) return Fail(kExitBadInput, st);
    std::cerr << "[server] evaluating " << flags.evaluate_checkpoint << " (iteration " << trainer->iteration()
              << ") on the " << flags.eval_split << " split\n";
  } else if (eval_mode) {
    std::cerr << "[server] evaluating the scripted policy '" << flags.evaluate_policy << "' on the "
              << flags.eval_split << " split\n";
  } else if (!resume_from.empty()) {
    // A policy-only export holds the networks alone: its maps are recomputed
    // for this run's objects (LoadPolicy); a training checkpoint loads whole.
    // A verification loads whole, as a resume would: an export fails it.
    const bool whole = flags.verify_only || !policy_only;
    if (auto st = whole ? trainer->Load(resume_from) : trainer->LoadPolicy(resume_from); !st.ok()) {
      return Fail(kExitBadInput, st);
    }
    if (flags.verify_only) {
      PrintCheckpointState(*trainer, *run, resume_from);
      return 0;
    }
    std::cerr << "[server] serving " << resume_from << " (iteration " << trainer->iteration() << ")\n";
  } else if (fs::exists(ckpt_dir)) {
    auto loaded = trainer->LoadLatest(ckpt_dir);
    if (loaded.ok()) {
      // Every environment restarts with the new assignment: no segment of
      // the checkpoint can continue, but the success EMAs carry over.
      trainer->RestartAllSlots();
      for (const auto& s : loaded->skipped) std::cerr << "[server] skipped checkpoint " << s << "\n";
      // The learning state a resume starts from, in the figures Status and
      // --verify-checkpoint report (the soak compares them).
      const std::vector<float> rates = trainer->ObjectSuccessRates();
      int64_t records = 0;
      for (const learner::BufferFill& f : trainer->ObjectBufferFill()) records += f.records;
      double mean_success = 0;
      for (float r : rates) mean_success += r;
      if (!rates.empty()) mean_success /= static_cast<double>(rates.size());
      std::cerr << "[server] resumed from " << loaded->path << " (iteration " << trainer->iteration()
                << ", " << trainer->env_steps() << " env steps, mean training success "
                << absl::StrFormat("%.6f", mean_success) << ", " << records << " contact-buffer records)\n";
      // Rows of the iterations the stop lost are trained again: one row per iteration.
      auto rewound = RewindMetricsFile((fs::path(flags.run_dir) / "metrics.jsonl").string(), trainer->iteration());
      if (!rewound.ok()) return Fail(kExitFailure, rewound.status());
      if (*rewound > 0)
        std::cerr << "[server] metrics.jsonl: " << *rewound << " row(s) after iteration " << trainer->iteration()
                  << " removed (written before the stop, ahead of their checkpoint)\n";
    } else if (loaded.status().code() == absl::StatusCode::kFailedPrecondition) {
      return Fail(kExitBadInput, loaded.status());  // the run directory holds another run
    } else if (loaded.status().code() != absl::StatusCode::kNotFound) {
      return Fail(kExitFailure, loaded.status());
    } else {
      std::cerr << "[server] no valid checkpoint in " << ckpt_dir << ": starting fresh\n";
    }
  }
  std::mutex trainer_mu;  // serialises the training thread, queries and admin calls

  // ---- hub, assets, services
  AssetStore store;
  std::vector<SlotSpec> slots;
  for (size_t i = 0; i < run->objects.size(); ++i) {
    const assets::TaskObject& obj = run->objects[i]->object;
    store.Add(obj.content_hash, obj.asset_dir);
    for (int r = 0; r < cfg.replicas; ++r) {
      SlotSpec s;
      s.slot_id = static_cast<int>(i) * cfg.replicas + r;
      s.object_index = static_cast<int>(i);
      s.object_id = obj.id;
      s.task = run->tasks[i];
      s.asset_hash = obj.content_hash;
      s.target_link = obj.target_link;
      s.seed = cfg.seed * 1000003ull + static_cast<uint64_t>(s.slot_id);
      if (eval_mode) {
        // A seed stream per evaluation slot, apart from the training seeds.
        const uint64_t base = flags.eval_seed != 0 ? flags.eval_seed : cfg.seed + 0x5EEDull;
        s.seed = base * 2654435761ull + 7919ull * static_cast<uint64_t>(s.slot_id) + 1;
      }
      slots.push_back(s);
    }
  }
  HubOptions hub_opts;
  hub_opts.task = cfg.task;
  hub_opts.env_config_json = env_config_json->dump();
  for (const auto& [t, j] : env_configs) {
    if (t != cfg.task) hub_opts.task_env_configs[t] = j.dump();
  }
  hub_opts.horizon = lcfg->ppo.horizon;
  hub_opts.max_batch_delay = std::chrono::milliseconds(cfg.max_batch_delay_ms);
  hub_opts.schedule = *ParseSchedule(cfg.schedule);  // validated with the config
  hub_opts.worker_timeout = std::chrono::milliseconds(static_cast<int64_t>(cfg.worker_timeout_s * 1000));
  hub_opts.min_workers_to_start = std::max(cfg.min_workers_to_start, flags.spawn_workers);
  hub_opts.start_grace = std::chrono::milliseconds(static_cast<int64_t>(cfg.start_grace_s * 1000));
  for (const auto* o : run->objects) {
    hub_opts.diagnostics_objects.push_back({o->object.id, assets::HandleKindOf(o->object)});
  }
  ServerMetrics server_metrics;  // /metrics (--http)
  hub_opts.on_inference = [&server_metrics](double s) { server_metrics.ObserveInference(s); };
  // The training curves the dashboard draws; a resumed run shows its whole
  // history from the metrics.jsonl it appends to.
  const bool training_mode = !eval_mode && flags.serve_checkpoint.empty();
  MetricsSeries curves;
  const std::string metrics_path = (fs::path(flags.run_dir) / "metrics.jsonl").string();
  if (training_mode && fs::exists(metrics_path)) {
    auto skipped = curves.LoadJsonl(metrics_path);
    if (!skipped.ok()) std::cerr << "[server] " << skipped.status().message() << "\n";
  }
  LockedTrainerBackend backend(trainer.get(), &trainer_mu);
  // Evaluation mode: the same hub drives an EvaluationBackend.
  std::unique_ptr<EvalPolicy> eval_policy;
  std::unique_ptr<EvaluationBackend> eval_backend;
  if (eval_mode) {
    if (!flags.evaluate_policy.empty()) {
      auto p = MakeScriptedEvalPolicy(flags.evaluate_policy, trainer->action_dim());
      if (!p.ok()) return Fail(kExitBadInput, p.status());
      eval_policy = std::move(*p);
    } else {
      eval_policy = std::make_unique<TrainerEvalPolicy>(trainer.get(), &trainer_mu, flags.evaluate_checkpoint);
    }
    std::vector<int> slot_objects;
    for (const SlotSpec& s : slots) slot_objects.push_back(s.object_index);
    std::vector<std::string> ids;
    for (const auto* o : run->objects) ids.push_back(o->object.id);
    eval_backend = std::make_unique<EvaluationBackend>(eval_policy.get(), slot_objects, ids, flags.eval_rounds,
                                                       trainer->policy_version());
  }
  RolloutHub hub(hub_opts, slots, eval_mode ? static_cast<PolicyBackend*>(eval_backend.get()) : &backend);
  if (!eval_mode) hub.set_start_iteration(trainer->iteration(), trainer->env_steps());
  const int64_t env_steps_at_start = trainer->env_steps();  // evaluation counts its own steps

  std::string last_checkpoint;
  int64_t last_checkpoint_iteration = 0;
  auto checkpoint = [&]() -> absl::StatusOr<std::string> {
    std::lock_guard<std::mutex> lock(trainer_mu);
    auto path = trainer->SaveToDirectory(ckpt_dir);
    if (path.ok()) {
      last_checkpoint = *path;
      last_checkpoint_iteration = trainer->iteration();
    }
    return path;
  };
  const auto started = std::chrono::steady_clock::now();

  AdminHooks hooks;
  hooks.status = [&]() {
    v1::StatusResponse r;
    HubSnapshot snap = hub.Snapshot();
    r.set_task(cfg.task);
    r.set_mode(eval_mode ? "evaluate" : flags.serve_checkpoint.empty() ? "train" : "serve");
    r.set_iteration(snap.iteration);
    r.set_env_steps(snap.env_steps);
    r.set_run_dir(flags.run_dir);
    r.set_uptime_seconds(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
    for (const auto& w : snap.workers) {
      auto* ws = r.add_workers();
      ws->set_worker_id(w.id);
      ws->set_worker_name(w.name);
      ws->set_hostname(w.hostname);
      ws->set_slots(w.slots);
      ws->set_seconds_since_heard(w.seconds_since_heard);
      ws->set_env_steps(w.env_steps);
    }
    const nlohmann::json last_row = curves.LastRow();
    if (last_row.is_object()) r.set_env_steps_per_second(last_row.value("env_steps_per_s", 0.f));
    std::lock_guard<std::mutex> lock(trainer_mu);
    r.set_policy_version(trainer->policy_version());
    r.set_model_version(trainer->model_version());
    r.set_last_checkpoint(last_checkpoint);
    const std::vector<float> rates = trainer->ObjectSuccessRates();
    const std::vector<learner::BufferFill> fill = trainer->ObjectBufferFill();
    double sum = 0;
    for (size_t i = 0; i < run->objects.size(); ++i) {
      auto* os = r.add_objects();
      os->set_object_id(run->objects[i]->object.id);
      os->set_split(assets::SplitName(run->objects[i]->split));
      os->set_subcategory(assets::SubcategoryName(run->objects[i]->object.subcategory));
      os->set_handle_kind(assets::HandleKindOf(run->objects[i]->object));
      os->set_success_rate(i < rates.size() ? rates[i] : 0.f);
      if (i < fill.size()) {
        os->set_buffer_fill(fill[i].records);
        os->set_buffer_capacity(fill[i].capacity);
      }
      sum += os->success_rate();
    }
    r.set_mean_success_train(run->objects.empty() ? 0.f : static_cast<float>(sum / run->objects.size()));
    return r;
  };
  hooks.checkpoint = [&]() -> absl::StatusOr<v1::CheckpointResponse> {
    auto path = checkpoint();
    if (!path.ok()) return path.status();
    v1::CheckpointResponse r;
    r.set_path(*path);
    std::lock_guard<std::mutex> lock(trainer_mu);
    r.set_iteration(last_checkpoint_iteration);
    return r;
  };
  // Evaluation result, published once by the training thread.
  std::mutex eval_mu;
  std::condition_variable eval_cv;
  bool eval_done = false;
  absl::Status eval_status = absl::UnavailableError("the evaluation has not finished");
  EvalResult eval_result;
  std::atomic<bool> stop_requested{false};
  if (eval_mode) {
    hooks.evaluate = [&](const v1::EvaluateRequest& req) -> absl::StatusOr<v1::EvaluateResponse> {
      const std::string mine = flags.evaluate_checkpoint.empty() ? "policy:" + flags.evaluate_policy
                                                                 : flags.evaluate_checkpoint;
      auto differs = [&](const std::string& what) {
        return absl::FailedPreconditionError(absl::StrCat(
            "this evaluation server evaluates ", mine, " on the ", flags.eval_split, " split with ",
            flags.eval_rounds, " rounds x ", flags.eval_replicas, " replicas; the request's ", what,
            " differs (start another with e2eaff-server --evaluate or e2eaffctl eval)"));
      };
      if (!req.checkpoint().empty() && req.checkpoint() != mine) return differs("checkpoint");
      if (req.split() != flags.eval_split) return differs("split");
      if (req.rounds() != 0 && req.rounds() != flags.eval_rounds) return differs("rounds");
      if (req.replicas() != 0 && req.replicas() != flags.eval_replicas) return differs("replicas");
      std::unique_lock<std::mutex> lock(eval_mu);
      eval_cv.wait(lock, [&] { return eval_done || stop_requested.load(); });
      if (!eval_done) return absl::UnavailableError("the server stopped before the evaluation finished");
      if (!eval_status.ok()) return eval_status;
      v1::EvaluateResponse resp;
      resp.set_task(cfg.task);
      resp.set_split(eval_result.split);
      for (const auto& o : eval_result.objects) {
        auto* out = resp.add_objects();
        out->set_object_id(o.object_id);
        out->set_episodes(o.episodes);
        out->set_successes(o.successes);
        out->set_success_rate(static_cast<float>(o.success_rate));
        out->set_subcategory(o.subcategory);
        out->set_handle_kind(o.handle_kind);
      }
      resp.set_average_success_rate(static_cast<float>(eval_result.average_success_rate));
      resp.set_master_percentage(static_cast<float>(eval_result.master_percentage));
      return resp;
    };
  }
  // Admin.Shutdown(checkpoint: false) stops without writing one; signals and
  // Shutdown(checkpoint: true) write the final checkpoint.
  std::atomic<bool> final_checkpoint{true};
  hooks.shutdown = [&](bool write_checkpoint) {
    final_checkpoint = write_checkpoint;
    stop_requested = true;
    hub.RequestStop("shutdown requested");
    std::lock_guard<std::mutex> lock(eval_mu);
    eval_cv.notify_all();
  };

  LearnerService learner_service(&hub, &store, token);
  AdminService admin_service(hooks, token);
  auto query_opts = QueryBatchOptions::FromJson(cfg.query);
  if (!query_opts.ok()) return Fail(kExitBadInput, query_opts.status());
  QueryBatcher query_batcher(*query_opts, trainer.get(), &trainer_mu);
  AffordanceService affordance_service(trainer.get(), &trainer_mu, &query_batcher, cfg.task,
                                       cfg.max_query_points, run->objects);
  affordance_service.set_query_observer([&server_metrics](double s, grpc::StatusCode code) {
    server_metrics.ObserveQuery(s, static_cast<absl::StatusCode>(code));
  });
  auto creds = rpc::MakeServerCredentials({flags.tls_cert, flags.tls_key});
  if (!creds.ok()) return Fail(kExitBadInput, creds.status());
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int bound_port = 0;
  builder.AddListeningPort(cfg.listen, *creds, &bound_port);
  builder.SetMaxReceiveMessageSize(16 << 20);
  builder.SetMaxSendMessageSize(64 << 20);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 1000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
  // gRPC binds with SO_REUSEPORT by default: a second server on a port in use
  // would start, and the kernel would share new connections between the two
  // (workers of one run joining the other). A port in use is an error.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  if (flags.serve_checkpoint.empty()) builder.RegisterService(&learner_service);
  builder.RegisterService(&admin_service);
  builder.RegisterService(&affordance_service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || bound_port == 0) {
    return Fail(kExitBadInput, absl::UnavailableError(absl::StrCat(
                                   "cannot listen on '", cfg.listen,
                                   "' (in use by another server? choose another with --set server.listen=HOST:PORT)")));
  }
  // Per-service health (grpc.health.v1): "" and each service by its full
  // name. Serve-only mode has no Learner service: NOT_SERVING, so a probe for
  // a training server fails instead of getting NOT_FOUND's "unknown service".
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  const bool serves_learner = flags.serve_checkpoint.empty();
  if (health != nullptr) {
    health->SetServingStatus("", true);
    health->SetServingStatus(v1::Affordance::service_full_name(), true);
    health->SetServingStatus(v1::Admin::service_full_name(), true);
    health->SetServingStatus(v1::Learner::service_full_name(), serves_learner);
  }
  // Once stopping (final checkpoint, worker shutdown) every service reports
  // NOT_SERVING, so load balancers stop sending work before the port closes.
  auto health_stopping = [&] {
    if (health != nullptr) health->Shutdown();
  };
  std::unique_ptr<HttpDashboard> dashboard;
  if (!flags.http_listen.empty()) {
    DashboardSources src;
    src.status = hooks.status;
    src.object_map = [&affordance_service](const std::string& id) -> absl::StatusOr<v1::ObjectMapResponse> {
      grpc::ServerContext ctx;
      v1::ObjectMapRequest req;
      req.set_object_id(id);
      v1::ObjectMapResponse resp;
      const grpc::Status st = affordance_service.ObjectMap(&ctx, &req, &resp);
      if (!st.ok()) return rpc::FromGrpc(st);
      return resp;
    };
    src.query_queue_depth = [&query_batcher] { return query_batcher.QueueDepth(); };
    src.curves = training_mode ? &curves : nullptr;
    src.metrics = &server_metrics;
    src.config = cfg.raw;
    auto d = HttpDashboard::Start(flags.http_listen, token, std::move(src));
    if (!d.ok()) return Fail(kExitBadInput, d.status());
    dashboard = std::move(*d);
    std::cerr << "[server] dashboard on http://" << dashboard->host() << ":" << dashboard->port() << "/"
              << (token.empty() ? "" : " (token required for /api and /metrics)") << "\n";
  }
  std::cerr << "[server] listening on " << cfg.listen << (flags.tls_cert.empty() ? "" : " (TLS)")
            << (token.empty() ? "" : " (token required)") << "; task " << cfg.task_name << ", "
            << run->objects.size() << " objects x " << cfg.replicas << " replicas\n";

  // ---- signals: a thread waits for them so the stop path can take locks.
  std::atomic<bool> exiting{false};
  std::thread signal_thread([&] {
    const int sig = rpc::WaitForStopSignal();
    if (exiting || sig == 0) return;
    std::cerr << "[server] signal " << sig << ": stopping after a checkpoint\n";
    stop_requested = true;
    hub.RequestStop("server stopping");
    std::lock_guard<std::mutex> lock(eval_mu);
    eval_cv.notify_all();
  });

  int exit_code = 0;
  if (!flags.serve_checkpoint.empty()) {
    while (!stop_requested) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    health_stopping();
  } else {
    std::unique_ptr<WorkerSupervisor> supervisor;
    if (flags.spawn_workers > 0) {
      const std::string worker_bin = flags.worker_binary.empty() ? DefaultWorkerBinary(flags.self_path)
                                                                 : flags.worker_binary;
      std::vector<std::vector<std::string>> argvs;
      // An evaluation holds a finished slot on its worker until every slot
      // is done, so the local workers together must hold all the slots.
      int envs_per_worker = cfg.envs_per_worker;
      if (eval_mode) {
        const int needed = (static_cast<int>(slots.size()) + flags.spawn_workers - 1) / flags.spawn_workers;
        if (needed > envs_per_worker) {
          std::cerr << "[server] evaluation: " << slots.size() << " environments on " << flags.spawn_workers
                    << " local workers: " << needed << " per worker (server.envs_per_worker "
                    << envs_per_worker << " raised)\n";
          envs_per_worker = needed;
        }
      } else if (static_cast<int64_t>(envs_per_worker) * flags.spawn_workers < static_cast<int64_t>(slots.size())) {
        // Training runs on whatever slots are assigned; the rest wait for a
        // remote worker, which a one-machine run never gets.
        std::cerr << "[server] warning: " << slots.size() << " environments, but the " << flags.spawn_workers
                  << " local workers hold " << envs_per_worker * flags.spawn_workers
                  << " (server.envs_per_worker " << envs_per_worker
                  << "); the others wait for remote workers. Raise server.envs_per_worker to "
                  << (static_cast<int>(slots.size()) + flags.spawn_workers - 1) / flags.spawn_workers
                  << " to run them all locally.\n";
      }
      for (int i = 0; i < flags.spawn_workers; ++i) {
        std::vector<std::string> argv = {worker_bin, "--server", absl::StrCat("127.0.0.1:", bound_port),
                                         "--threads", std::to_string(cfg.worker_threads),
                                         "--max-envs", std::to_string(envs_per_worker),
                                         "--name", absl::StrCat("local-", i),
                                         "--cache-dir", (fs::path(flags.run_dir) / "worker-cache").string(),
                                         "--parent-pid", std::to_string(getpid())};
        if (!flags.token_file.empty()) {
          argv.push_back("--token-file");
          argv.push_back(flags.token_file);
        }
        if (!flags.record_episodes.empty()) {
          for (const std::string& a : {std::string("--record-episodes"),
                                       (fs::path(flags.record_episodes) / absl::StrCat("local-", i)).string(),
                                       std::string("--record-limit"), std::to_string(flags.record_limit)}) {
            argv.push_back(a);
          }
        }
        if (!flags.tls_cert.empty()) {
          argv.push_back("--tls-ca");
          argv.push_back(flags.tls_cert);
          argv.push_back("--tls-target-name");
          argv.push_back("localhost");
        }
        argvs.push_back(argv);
      }
      supervisor = std::make_unique<WorkerSupervisor>(argvs);
      if (auto st = supervisor->Start(); !st.ok()) return Fail(kExitBadInput, st);
      std::cerr << "[server] started " << flags.spawn_workers << " local workers (" << worker_bin << ")\n";
    }
    if (eval_mode) {
      exit_code = RunEvaluation(flags, cfg, *run, trainer.get(), &trainer_mu, &hub, eval_backend.get(), started,
                                stop_requested, [&](absl::Status st, EvalResult result) {
                                  std::lock_guard<std::mutex> lock(eval_mu);
                                  eval_status = std::move(st);
                                  eval_result = std::move(result);
                                  eval_done = true;
                                  eval_cv.notify_all();
                                });
      if (supervisor) supervisor->Stop();
      if (!flags.eval_exit) {
        while (!stop_requested) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      health_stopping();
      std::this_thread::sleep_for(std::chrono::milliseconds(200));  // let Evaluate answers go out
      server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
      exiting = true;
      rpc::WakeStopSignalWaiter();
      signal_thread.join();
      return exit_code;
    }
    MetricsLog metrics;
    if (auto st = metrics.Open(metrics_path); !st.ok()) {
      return Fail(kExitFailure, st);
    }
    double first_success = -1, last_success = 0;
    EpisodeWindows episode_windows(static_cast<int>(slots.size()));
    auto on_iteration = [&](const nlohmann::json& row_in) {
      nlohmann::json row = row_in;
      row["wall_seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      row["time"] = static_cast<int64_t>(std::time(nullptr));
      if (cfg.tasks.size() > 1) row["mean_success_by_task"] = SuccessByTask(*run, *trainer, trainer_mu);
      const double success = row.value("mean_success_train", 0.0);
      if (first_success < 0) first_success = success;
      last_success = success;
      episode_windows.Add(row);
      curves.Append(row);
      if (auto st = metrics.Append(row); !st.ok()) std::cerr << "[server] " << st.message() << "\n";
      std::cerr << FormatProgressLine(row) << "\n";
      const int64_t it = row.value("iteration", int64_t{0});
      // (Not after a Shutdown that asked for no checkpoint: the iteration
      // that was running when it came finishes first.)
      if (it % cfg.checkpoint_every == 0 && !(stop_requested && !final_checkpoint)) {
        auto path = checkpoint();
        if (!path.ok()) std::cerr << "[server] checkpoint failed: " << path.status().message() << "\n";
      }
      if (cfg.max_iterations > 0 && it >= cfg.max_iterations) return false;
      if (cfg.time_budget_s > 0 && row.value("wall_seconds", 0.0) >= cfg.time_budget_s) return false;
      return !stop_requested.load();
    };
    absl::Status st = hub.Run(on_iteration);
    if (!st.ok()) {
      std::cerr << "[server] training stopped: " << st.message() << "\n";
      exit_code = kExitFailure;
    }
    hub.RequestStop("training finished");
    health_stopping();
    if (!final_checkpoint) {
      std::cerr << "[server] no final checkpoint (Admin.Shutdown with checkpoint: false)\n";
    } else if (auto path = checkpoint(); path.ok()) {
      std::cerr << "[server] checkpoint " << *path << "\n";
    } else {
      std::cerr << "[server] final checkpoint failed: " << path.status().message() << "\n";
      exit_code = kExitFailure;
    }
    if (supervisor) supervisor->Stop();
    // Two views of the same episodes: the EMA of final-step success the
    // learner tracks (method.md §2; any-step or moved with cp_training.success_signal)
    // and the share of episodes in which the criterion held at some step
    // (the evaluation criterion, §10).
    std::string episodes;
    if (!episode_windows.empty()) {
      const EpisodeWindows::Rates first = episode_windows.first(), last = episode_windows.last();
      episodes = absl::StrFormat(
          "; training episodes successful at the end: %.0f%% of the last %d (first %d: %.0f%%), "
          "at some step: %.0f%% (first: %.0f%%)",
          100 * last.final_step, last.episodes, first.episodes, 100 * first.final_step, 100 * last.any_step,
          100 * first.any_step);
    }
    const double session_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    std::cout << absl::StrFormat(
                     "training-object success rate: %.3f (%s EMA; first iteration %.3f)%s; "
                     "after %d iterations, %lld env steps, %.0f s (%.0f env steps/s in this process)\n",
                     last_success,
                     SuccessSignalLabel(trainer->config().cp_training.success_signal),
                     std::max(first_success, 0.0), episodes, static_cast<int>(trainer->iteration()),
                     static_cast<long long>(trainer->env_steps()), session_s,
                     session_s > 0 ? static_cast<double>(trainer->env_steps() - env_steps_at_start) / session_s : 0.0)
              << std::flush;
  }
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  {
    const QueryBatcherStats qs = query_batcher.Stats();
    std::cerr << absl::StrFormat(
        "[server] queries: %d answered and %d failed in %d batches (largest %d), %d rejected, %d expired, %d cancelled; "
        "%.2f s in batches\n",
        qs.answered, qs.failed, qs.batches, qs.max_batch_seen, qs.rejected, qs.expired, qs.cancelled, qs.run_seconds);
  }
  exiting = true;
  rpc::WakeStopSignalWaiter();
  signal_thread.join();
  return exit_code;
}

}  // namespace e2eaff::server
