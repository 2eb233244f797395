// e2eaffctl experiment run | table | figures: the paper's experiments
// (method.md §10) on this system — per (method, task): train with
// e2eaff-server --spawn-workers for a budget, evaluate the final checkpoint on
// the train and test splits (Admin.Evaluate of an evaluation server), write
// result.json; then Tables 1–3 in markdown and Fig. 4 / Fig. 5 style
// affordance-map pictures. Presets: configs/experiments/*.json (docs/EVALUATION.md).
//
// Layout of an experiment directory (one cell = method x task x seed):
//   OUT/grid.json                        the cells asked for so far (for `experiment status`)
//   OUT/<method>/<task>/s<seed>/train/   the training run (config.json, checkpoints, metrics.jsonl, server.log)
//   OUT/<method>/<task>/s<seed>/eval_<split>/ evaluation server run (eval_<split>.json, maps_<split>.json)
//   OUT/<method>/<task>/s<seed>/result.json   {method, task, seed, budget, iterations, env_steps, train, test}
//   OUT/<method>/<task>/s<seed>/running.json  {pid, started}: while a runner works on the cell
//   OUT/<method>/all_tasks/s<seed>/train/     a multi-task method's one training per seed (its overrides
//                                        name tasks=); each OUT/<method>/<task>/s<seed>/ then holds only
//                                        that task's evaluations
//   OUT/tables.md, OUT/fig4_affordance_maps.png, OUT/fig5_vs_two_stage.png,
//   OUT/curves_<task>.png                training success vs env steps, mean over seeds with a min-max band
//   OUT/exports/<task>-<method>-s<seed>.e2ck  each cell's policy-only export (for results/checkpoints/)
// A rerun skips cells with a result.json and continues the others from their
// training's last checkpoint (the server resumes a run directory), so a grid
// longer than one sitting is finished cell by cell. Results of the layout
// before seeds (OUT/<method>/<task>/result.json) are read as seed 1.
#include <algorithm>
#include <cmath>
#include <cerrno>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <tuple>

#include <signal.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/command.h"
#include "cli/local_runs.h"
#include "server/seed_statistics.h"
#include "server/task_names.h"
#include "viz/cloud_picture.h"
#include "viz/draw.h"
#include "viz/plot.h"
#include "viz/png.h"

namespace e2eaff::cli {

namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kTasks = {"close_door", "open_door", "push_drawer", "pull_drawer"};
const std::vector<std::string> kMethods = {"rlafford", "no_cp", "no_mpr", "no_mpo", "two_stage", "multi_task"};

std::string MethodLabel(const std::string& m) {
  static const std::map<std::string, std::string> labels = {
      {"rlafford", "this method"}, {"no_cp", "RL without CP"},   {"no_mpr", "w/o MPR"},
      {"no_mpo", "w/o MPO"},       {"two_stage", "two stage"},    {"multi_task", "multi-task PPO (oracle)"}};
  auto it = labels.find(m);
  return it == labels.end() ? m : it->second;
}

// The paper's numbers (method.md §10), percent, train / test per task in kTasks order.
struct PaperRow {
  double v[8];
};
const std::map<std::string, PaperRow>& PaperAr() {
  static const std::map<std::string, PaperRow> t = {
      {"rlafford", {{97.2, 94.3, 51.9, 34.4, 97.2, 94.9, 22.4, 19.4}}},
      {"no_cp", {{73.0, 71.0, 10.3, 4.7, 85.8, 82.7, 9.9, 7.6}}},
      {"no_mpr", {{84.7, 91.8, 21.8, 10.3, 94.0, 94.5, 13.9, 5.3}}},
      {"no_mpo", {{84.8, 83.7, 1.1, 1.4, 80.3, 82.9, 14.5, 9.0}}},
      {"two_stage", {{95.9, 91.8, 27.5, 11.5, 91.9, 95.2, 11.9, 10.4}}}};
  return t;
}
const std::map<std::string, PaperRow>& PaperMp() {
  static const std::map<std::string, PaperRow> t = {
      {"rlafford", {{100, 100, 59.1, 41.7, 100, 100, 15.9, 6.3}}},
      {"no_cp", {{75.0, 66.7, 6.8, 0.0, 86.1, 81.3, 0.0, 0.0}}}};
  return t;
}

// ---- presets

struct Preset {
  std::string path, description, base_config;
  std::map<std::string, std::string> task_configs;
  std::vector<std::string> set;
  std::map<std::string, std::vector<std::string>> task_set;
  double time_budget_s = 0;
  int workers = 2;
  int eval_rounds = 16, eval_replicas = 8, eval_workers = 2;
  std::vector<std::string> eval_set;
  std::map<std::string, std::vector<std::string>> methods;
  // method -> task -> overrides applied after the method's (e.g. a
  // two-stage switch sized to the task's run length).
  std::map<std::string, std::map<std::string, std::vector<std::string>>> method_task_set;
  std::vector<int> seeds = {1};
};

absl::StatusOr<Preset> LoadPreset(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open preset '", path, "'"));
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError(absl::StrCat(path, ": not a JSON object"));
  Preset p;
  p.path = path;
  const fs::path dir = fs::path(path).parent_path();
  auto rel = [&](const std::string& f) { return fs::path(f).is_absolute() ? f : (dir / f).lexically_normal().string(); };
  static const std::set<std::string> known = {"description", "base_config", "task_configs", "set", "task_set",
                                              "method_task_set", "time_budget_s", "workers", "eval", "methods",
                                              "seeds"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!known.count(it.key())) return absl::InvalidArgumentError(absl::StrCat(path, ": unknown key '", it.key(), "'"));
  }
  try {
    p.description = j.value("description", std::string());
    if (!j.contains("base_config")) return absl::InvalidArgumentError(absl::StrCat(path, ": base_config: missing"));
    p.base_config = rel(j.at("base_config").get<std::string>());
    const nlohmann::json task_configs = j.value("task_configs", nlohmann::json::object());
    for (auto& [t, f] : task_configs.items()) p.task_configs[t] = rel(f.get<std::string>());
    p.set = j.value("set", std::vector<std::string>{});
    const nlohmann::json task_set = j.value("task_set", nlohmann::json::object());
    for (auto& [t, s] : task_set.items()) p.task_set[t] = s.get<std::vector<std::string>>();
    p.time_budget_s = j.value("time_budget_s", 0.0);
    p.workers = j.value("workers", 2);
    const nlohmann::json e = j.value("eval", nlohmann::json::object());
    for (auto it = e.begin(); it != e.end(); ++it) {
      if (it.key() != "rounds" && it.key() != "replicas" && it.key() != "workers" && it.key() != "set")
        return absl::InvalidArgumentError(absl::StrCat(path, ": unknown key 'eval.", it.key(), "'"));
    }
    p.eval_rounds = e.value("rounds", 16);
    p.eval_replicas = e.value("replicas", 8);
    p.eval_workers = e.value("workers", p.workers);
    p.eval_set = e.value("set", std::vector<std::string>{});
    if (!j.contains("methods") || !j["methods"].is_object())
      return absl::InvalidArgumentError(absl::StrCat(path, ": methods: missing or not an object"));
    for (auto& [m, s] : j["methods"].items()) p.methods[m] = s.get<std::vector<std::string>>();
    const nlohmann::json mts = j.value("method_task_set", nlohmann::json::object());
    for (auto& [m, by_task] : mts.items()) {
      if (!p.methods.count(m))
        return absl::InvalidArgumentError(absl::StrCat(path, ": method_task_set: '", m, "' is not one of methods"));
      for (auto& [t, s] : by_task.items()) {
        if (std::find(kTasks.begin(), kTasks.end(), t) == kTasks.end())
          return absl::InvalidArgumentError(absl::StrCat(path, ": method_task_set.", m, ": unknown task '", t, "'"));
        p.method_task_set[m][t] = s.get<std::vector<std::string>>();
      }
    }
    if (j.contains("seeds")) p.seeds = j["seeds"].get<std::vector<int>>();
  } catch (const nlohmann::json::exception& ex) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", ex.what()));
  }
  for (auto& [t, f] : p.task_configs) {
    if (std::find(kTasks.begin(), kTasks.end(), t) == kTasks.end())
      return absl::InvalidArgumentError(absl::StrCat(path, ": task_configs: unknown task '", t, "'"));
  }
  if (p.seeds.empty() || *std::min_element(p.seeds.begin(), p.seeds.end()) < 0)
    return absl::InvalidArgumentError(absl::StrCat(path, ": seeds: a non-empty list of seeds >= 0 required"));
  if (p.time_budget_s < 0 || p.workers < 1 || p.eval_rounds < 1 || p.eval_replicas < 1 || p.eval_workers < 1)
    return absl::InvalidArgumentError(absl::StrCat(path, ": time_budget_s >= 0, workers, eval.rounds, eval.replicas and eval.workers >= 1 required"));
  return p;
}

std::vector<std::string> Expand(const std::string& v, const std::vector<std::string>& all) {
  if (v == "all") return all;
  std::vector<std::string> out;
  std::stringstream ss(v);
  std::string item;
  while (std::getline(ss, item, ',')) if (!item.empty()) out.push_back(item);
  return out;
}

// ---- run

struct RunFlags {
  std::string preset = "configs/experiments/default.json";
  std::string method = "rlafford", task = "push_drawer", out;
  double budget_s = -1;
  int eval_rounds = 0, eval_replicas = 0;  // 0: the preset's
  std::vector<std::string> overrides;
  std::string seeds;  // "1,2,3"; empty: the preset's
  bool force = false, no_figures = false;
};

nlohmann::json LastMetricsRow(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line)) if (!line.empty()) last = line;
  nlohmann::json j = nlohmann::json::parse(last, nullptr, false);
  return j.is_discarded() ? nlohmann::json::object() : j;
}

// The tasks a multi-task method trains on (its last `tasks=` override, read
// as the server reads it: "all", a comma list or a JSON list); empty for a
// single-task method.
absl::StatusOr<std::vector<std::string>> MethodTasks(const std::vector<std::string>& sets) {
  std::vector<std::string> out;
  for (const std::string& s : sets) {
    if (s.rfind("tasks=", 0) != 0) continue;
    nlohmann::json value = nlohmann::json::parse(s.substr(6), nullptr, false);
    if (value.is_discarded()) value = s.substr(6);  // a bare string, as in --set
    auto tasks = server::ParseTaskList(value);
    if (!tasks.ok()) return tasks.status();
    out.clear();
    for (v1::Task t : *tasks) out.push_back(server::TaskName(t));
  }
  return out;
}

nlohmann::json ReadJsonObject(const std::string& path) {
  std::ifstream in(path);
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  return j.is_object() ? j : nlohmann::json::object();
}

// catalogue.max_objects of a base config (0 = all, also when unreadable).
int BaseMaxObjects(const std::string& config_path) {
  const nlohmann::json j = ReadJsonObject(config_path);
  if (!j.contains("catalogue") || !j["catalogue"].is_object()) return 0;
  const nlohmann::json& v = j["catalogue"].value("max_objects", nlohmann::json(0));
  return v.is_number_integer() ? v.get<int>() : 0;
}

// Trains one run (resuming its checkpoints if the directory has them) and
// returns the final checkpoint and the result fields of the training.
absl::StatusOr<std::pair<std::string, nlohmann::json>> TrainRun(const std::string& method, const std::string& what,
                                                                const std::string& base,
                                                                const std::vector<std::string>& sets,
                                                                const fs::path& train_dir, double budget,
                                                                int workers) {
  std::cerr << "[experiment] " << method << " / " << what << ": training (" << base;
  for (const auto& s : sets) std::cerr << " --set " << s;
  std::cerr << ")\n";
  const auto t0 = std::chrono::steady_clock::now();
  LocalTrainOptions to;
  to.config = base;
  to.overrides = sets;
  to.run_dir = train_dir.string();
  to.workers = workers;
  to.timeout_s = budget > 0 ? budget + 900 : 30 * 24 * 3600.0;
  auto ckpt = RunLocalTraining(to);
  if (!ckpt.ok()) return ckpt.status();
  const double train_wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const nlohmann::json last = LastMetricsRow((train_dir / "metrics.jsonl").string());
  nlohmann::json fields = {{"base_config", base},
                           {"overrides", sets},
                           {"budget_s", budget},
                           {"train_dir", train_dir.string()},
                           {"train_wall_s", train_wall},
                           {"iterations", last.value("iteration", int64_t{0})},
                           {"env_steps", last.value("env_steps", int64_t{0})},
                           {"final_train_success_ema", last.value("mean_success_train", 0.0)},
                           {"checkpoint", *ckpt}};
  if (last.contains("mean_success_by_task")) fields["final_train_success_ema_by_task"] = last["mean_success_by_task"];
  return std::make_pair(*ckpt, fields);
}

// A cell's directory: OUT/<method>/<task>/s<seed>.
fs::path CellDir(const std::string& out, const std::string& method, const std::string& task, int seed) {
  return fs::path(out) / method / task / absl::StrCat("s", seed);
}

// Written to a temporary beside it and renamed: a runner killed mid-write
// leaves the old file or none, never half of one.
void WriteJsonAtomically(const fs::path& path, const nlohmann::json& j) {
  const fs::path tmp = path.string() + ".tmp";
  { std::ofstream(tmp) << j.dump(2) << "\n"; }
  std::error_code ec;
  fs::rename(tmp, path, ec);
}

// OUT/grid.json: the union of every cell asked for in OUT, with the preset
// and budget of the latest request (what `experiment status` reports on).
void RecordGrid(const std::string& out, const std::string& preset, const std::vector<std::string>& methods,
                const std::vector<std::string>& tasks, const std::vector<int>& seeds, double budget) {
  const fs::path path = fs::path(out) / "grid.json";
  nlohmann::json grid = ReadJsonObject(path.string());
  std::set<std::tuple<std::string, std::string, int>> cells;
  if (grid.contains("cells") && grid["cells"].is_array()) {
    for (const auto& c : grid["cells"]) {
      if (c.is_object()) cells.insert({c.value("method", ""), c.value("task", ""), c.value("seed", 1)});
    }
  }
  for (const auto& m : methods)
    for (const auto& t : tasks)
      for (int k : seeds) cells.insert({m, t, k});
  grid["preset"] = preset;
  grid["budget_s"] = budget;
  grid["cells"] = nlohmann::json::array();
  for (const auto& [m, t, k] : cells) grid["cells"].push_back({{"method", m}, {"task", t}, {"seed", k}});
  WriteJsonAtomically(path, grid);
}

// running.json in a cell's directory while this process works on it.
class CellClaim {
 public:
  explicit CellClaim(const fs::path& dir) : path_(dir / "running.json") {
    WriteJsonAtomically(path_, {{"pid", static_cast<int64_t>(getpid())},
                                {"started_unix", static_cast<int64_t>(std::time(nullptr))}});
  }
  ~CellClaim() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  CellClaim(const CellClaim&) = delete;
  CellClaim& operator=(const CellClaim&) = delete;

 private:
  fs::path path_;
};

int WriteTables(const std::string& dir, bool print);
int WriteFigures(const std::string& dir);

int RunExperiment(const RunFlags& f) {
  auto preset = LoadPreset(f.preset);
  if (!preset.ok()) {
    std::cerr << "e2eaffctl experiment: " << preset.status().message() << "\n";
    return kExitUsage;
  }
  if (f.out.empty()) {
    std::cerr << "e2eaffctl experiment run: --out DIR is required\n";
    return kExitUsage;
  }
  std::vector<std::string> methods = f.method == "all" ? std::vector<std::string>{} : Expand(f.method, {});
  if (f.method == "all") for (const auto& [m, s] : preset->methods) methods.push_back(m);
  const std::vector<std::string> tasks = Expand(f.task, kTasks);
  for (const auto& m : methods) {
    if (!preset->methods.count(m)) {
      std::cerr << "e2eaffctl experiment: method '" << m << "' is not in " << f.preset << "\n";
      return kExitUsage;
    }
  }
  for (const auto& t : tasks) {
    if (std::find(kTasks.begin(), kTasks.end(), t) == kTasks.end()) {
      std::cerr << "e2eaffctl experiment: unknown task '" << t << "'\n";
      return kExitUsage;
    }
  }
  const double budget = f.budget_s >= 0 ? f.budget_s : preset->time_budget_s;
  if (f.eval_rounds > 0) preset->eval_rounds = f.eval_rounds;
  if (f.eval_replicas > 0) preset->eval_replicas = f.eval_replicas;
  std::vector<int> seeds = preset->seeds;
  if (!f.seeds.empty()) {
    seeds.clear();
    for (const std::string& v : Expand(f.seeds, {})) {
      int k = -1;
      if (!absl::SimpleAtoi(v, &k) || k < 0) {
        std::cerr << "e2eaffctl experiment run: --seeds: '" << v << "' is not a seed (an integer >= 0)\n";
        return kExitUsage;
      }
      seeds.push_back(k);
    }
  }
  std::error_code mk;
  fs::create_directories(f.out, mk);
  RecordGrid(f.out, f.preset, methods, tasks, seeds, budget);
  int failures = 0;
  // Shared trainings (multi-task methods), by method: checkpoint and result fields.
  std::map<std::string, absl::StatusOr<std::pair<std::string, nlohmann::json>>> shared;
  for (const int seed : seeds) {
    for (const auto& t : tasks) {
      for (const auto& m : methods) {
        const std::string cell = absl::StrCat(m, " / ", t, " / seed ", seed);
        const fs::path dir = CellDir(f.out, m, t, seed);
        if (fs::exists(dir / "result.json") && !f.force) {
          std::cerr << "[experiment] " << cell << ": " << (dir / "result.json").string()
                    << " exists (--force to redo)\n";
          continue;
        }
        // A method whose overrides name `tasks=` trains one policy on those
        // tasks once (OUT/<method>/all_tasks/train); each task evaluates it.
        auto method_tasks_or = MethodTasks(preset->methods[m]);
        if (!method_tasks_or.ok()) {
          std::cerr << "[experiment] " << m << ": " << f.preset << ": " << method_tasks_or.status().message() << "\n";
          ++failures;
          continue;
        }
        const std::vector<std::string>& method_tasks = *method_tasks_or;
        const bool multi = !method_tasks.empty();
        if (multi && std::find(method_tasks.begin(), method_tasks.end(), t) == method_tasks.end()) {
          std::cerr << "[experiment] " << m << " / " << t << ": not one of the method's tasks; skipped\n";
          continue;
        }
        std::string base = preset->base_config;
        auto tc = preset->task_configs.find(t);
        if (!multi && tc != preset->task_configs.end() && fs::exists(tc->second)) base = tc->second;
        std::vector<std::string> sets = {"task=" + (multi ? method_tasks.front() : t)};
        sets.insert(sets.end(), preset->set.begin(), preset->set.end());
        if (!multi && preset->task_set.count(t)) {
          sets.insert(sets.end(), preset->task_set[t].begin(), preset->task_set[t].end());
        }
        sets.insert(sets.end(), preset->methods[m].begin(), preset->methods[m].end());
        if (!multi && preset->method_task_set.count(m) && preset->method_task_set[m].count(t)) {
          const auto& mt = preset->method_task_set[m][t];
          sets.insert(sets.end(), mt.begin(), mt.end());
        }
        sets.insert(sets.end(), f.overrides.begin(), f.overrides.end());
        if (budget > 0) sets.push_back(absl::StrCat("server.time_budget_s=", budget));
        sets.push_back(absl::StrCat("seed=", seed));
        const fs::path train_dir = multi ? fs::path(f.out) / m / "all_tasks" / absl::StrCat("s", seed) / "train"
                                         : dir / "train";
        const std::string shared_key = absl::StrCat(m, "/", seed);
        fs::create_directories(dir, mk);
        const CellClaim claim(dir);
        absl::StatusOr<std::pair<std::string, nlohmann::json>> trained = absl::UnknownError("not trained");
        // A finished multi-task training is kept in training.json beside it, so
        // a rerun evaluates the remaining tasks on the same checkpoint.
        const fs::path shared_record = train_dir.parent_path() / "training.json";
        if (multi && !shared.count(shared_key) && !f.force && fs::exists(shared_record)) {
          const nlohmann::json rec = ReadJsonObject(shared_record.string());
          const std::string ck = rec.value("checkpoint", std::string());
          if (!ck.empty() && fs::exists(ck)) {
            std::cerr << "[experiment] " << m << " / all tasks / seed " << seed << ": " << shared_record.string()
                      << " records the finished training (--force to retrain)\n";
            shared.emplace(shared_key, std::make_pair(ck, rec));
          }
        }
        if (multi && shared.count(shared_key)) {
          trained = shared.at(shared_key);
        } else {
          trained = TrainRun(m, absl::StrCat(multi ? "all tasks" : t, " / seed ", seed), base, sets, train_dir, budget,
                             preset->workers);
          if (multi) {
            shared.emplace(shared_key, trained);
            if (trained.ok()) std::ofstream(shared_record) << trained->second.dump(2) << "\n";
          }
        }
        if (!trained.ok()) {
          std::cerr << "[experiment] " << cell << ": " << trained.status().message() << "\n";
          ++failures;
          continue;
        }
        const std::string& ckpt = trained->first;
        nlohmann::json result = trained->second;
        // The cell's policy-only export, named for results/checkpoints/ (a few MB).
        const fs::path export_path = fs::path(f.out) / "exports" / absl::StrCat(t, "-", m, "-s", seed, ".e2ck");
        if (auto st = ExportPolicyLocally(ckpt, export_path.string(), (dir / "export.log").string()); st.ok()) {
          result["policy_export"] = export_path.string();
        } else {
          std::cerr << "[experiment] " << cell << ": no policy export: " << st.message() << "\n";
        }
        result["method"] = m;
        result["task"] = t;
        result["seed"] = seed;
        result["preset"] = f.preset;
        result["eval_rounds"] = preset->eval_rounds;
        result["eval_replicas"] = preset->eval_replicas;
        // A multi-task policy is evaluated on this task's objects, as many per
        // split as the base config's single-task runs use (the oracle may have
        // trained on fewer of them: docs/EVALUATION.md).
        std::vector<std::string> eval_sets;
        if (multi) eval_sets = {"task=" + t, absl::StrCat("catalogue.max_objects=", BaseMaxObjects(base))};
        const nlohmann::json run_cfg = ReadJsonObject((train_dir / "config.json").string());
        auto recorded = RecordedSimOverride((train_dir / "config.json").string(), t,
                                            run_cfg.value("task", std::string("push_drawer")));
        if (!recorded.ok()) {
          std::cerr << "[experiment] " << cell << ": " << recorded.status().message() << "\n";
          ++failures;
          continue;
        }
        if (!recorded->empty()) eval_sets.push_back(*recorded);
        eval_sets.insert(eval_sets.end(), preset->eval_set.begin(), preset->eval_set.end());
        bool ok = true;
        for (const std::string split : {"train", "test"}) {
          LocalEvalOptions eo;
          eo.config = (train_dir / "config.json").string();
          eo.checkpoint = ckpt;
          eo.split = split;
          eo.rounds = preset->eval_rounds;
          eo.replicas = preset->eval_replicas;
          eo.workers = preset->eval_workers;
          eo.overrides = eval_sets;
          eo.run_dir = (dir / ("eval_" + split)).string();
          std::cerr << "[experiment] " << cell << ": evaluating " << ckpt << " on " << split << "\n";
          auto r = RunLocalEvaluation(eo);
          if (!r.ok()) {
            std::cerr << "[experiment] " << cell << " " << split << ": " << r.status().message() << "\n";
            ok = false;
            break;
          }
          std::cerr << server::FormatEvalTable(*r);
          result[split] = server::EvalResultToJson(*r);
        }
        if (!ok) {
          ++failures;
          continue;
        }
        WriteJsonAtomically(dir / "result.json", result);
      }
    }
  }
  WriteTables(f.out, true);
  if (!f.no_figures) WriteFigures(f.out);
  return failures == 0 ? kExitOk : kExitFailure;
}

// ---- tables

struct SeedResult {
  int seed = 1;
  server::EvalResult split[2];  // train, test
};

struct Cell {
  bool have = false;
  double ar[2] = {0, 0}, mp[2] = {0, 0};  // train, test: means over the seeds
  std::vector<SeedResult> seeds;
};

// One result.json, or nullopt when it is missing or not a finished cell's.
std::optional<std::pair<SeedResult, nlohmann::json>> ReadResult(const fs::path& path, int default_seed) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("train") || !j.contains("test")) return std::nullopt;
  auto tr = server::EvalResultFromJson(j["train"]);
  auto te = server::EvalResultFromJson(j["test"]);
  if (!tr.ok() || !te.ok()) return std::nullopt;
  SeedResult r;
  r.seed = j.value("seed", default_seed);
  r.split[0] = *tr;
  r.split[1] = *te;
  return std::make_pair(std::move(r), std::move(j));
}

// The seed directories s<seed> (seed >= 0) of a cell's directory, by seed.
std::vector<std::pair<int, fs::path>> SeedDirs(const fs::path& cell) {
  std::vector<std::pair<int, fs::path>> out;
  std::error_code ec;
  for (const auto& sd : fs::directory_iterator(cell, ec)) {
    const std::string name = sd.path().filename().string();
    int k = -1;
    if (sd.is_directory() && name.size() > 1 && name[0] == 's' && absl::SimpleAtoi(name.substr(1), &k) && k >= 0)
      out.push_back({k, sd.path()});
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::map<std::string, std::map<std::string, Cell>> ReadResults(const std::string& dir, nlohmann::json* meta) {
  std::map<std::string, std::map<std::string, Cell>> cells;  // method -> task
  std::error_code ec;
  std::vector<fs::path> method_dirs;
  for (const auto& m : fs::directory_iterator(dir, ec))
    if (m.is_directory()) method_dirs.push_back(m.path());
  std::sort(method_dirs.begin(), method_dirs.end());
  for (const fs::path& m : method_dirs) {
    std::vector<fs::path> task_dirs;
    for (const auto& t : fs::directory_iterator(m, ec))
      if (t.is_directory()) task_dirs.push_back(t.path());
    std::sort(task_dirs.begin(), task_dirs.end());
    for (const fs::path& t : task_dirs) {
      // s<seed>/result.json, and the layout before seeds (result.json here) as seed 1.
      std::vector<std::pair<fs::path, int>> files = {{t / "result.json", 1}};
      for (const auto& [k, p] : SeedDirs(t)) files.push_back({p / "result.json", k});
      for (const auto& [file, default_seed] : files) {
        auto r = ReadResult(file, default_seed);
        if (!r) continue;
        const nlohmann::json& j = r->second;
        const std::string method = j.value("method", m.filename().string());
        const std::string task = j.value("task", t.filename().string());
        Cell& c = cells[method][task];
        c.have = true;
        c.seeds.push_back(r->first);
        (*meta).push_back({{"method", method}, {"task", task}, {"seed", r->first.seed},
                           {"budget_s", j.value("budget_s", 0.0)}, {"iterations", j.value("iterations", 0)},
                           {"env_steps", j.value("env_steps", 0)}, {"train_wall_s", j.value("train_wall_s", 0.0)},
                           {"eval", absl::StrCat(j.value("eval_rounds", 0), "x", j.value("eval_replicas", 0))},
                           {"train_objects", r->first.split[0].objects.size()},
                           {"test_objects", r->first.split[1].objects.size()}});
      }
    }
  }
  for (auto& [m, by_task] : cells) {
    for (auto& [t, c] : by_task) {
      std::sort(c.seeds.begin(), c.seeds.end(),
                [](const SeedResult& a, const SeedResult& b) { return a.seed < b.seed; });
      for (int sp = 0; sp < 2; ++sp) {
        double ar = 0, mp = 0;
        for (const SeedResult& r : c.seeds) ar += r.split[sp].average_success_rate, mp += r.split[sp].master_percentage;
        c.ar[sp] = 100 * ar / static_cast<double>(c.seeds.size());
        c.mp[sp] = 100 * mp / static_cast<double>(c.seeds.size());
      }
    }
  }
  return cells;
}

// Per cell and split: seeds, then AR and MP as mean, min-max over seeds and
// the 95 % two-level bootstrap interval (server/seed_statistics.h), percent.
std::string IntervalsMarkdown(const std::map<std::string, std::map<std::string, Cell>>& cells) {
  std::string s =
      "### Seeds and intervals\n\nper cell: mean over seeds, min–max over seeds, 95 % bootstrap interval over "
      "seeds × objects (server/seed_statistics.h), %\n\n"
      "| method | task | split | seeds | AR | AR min–max | AR 95 % CI | MP | MP min–max | MP 95 % CI |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& m : kMethods) {
    auto mi = cells.find(m);
    if (mi == cells.end()) continue;
    for (const auto& t : kTasks) {
      auto ci = mi->second.find(t);
      if (ci == mi->second.end()) continue;
      for (int sp = 0; sp < 2; ++sp) {
        std::vector<server::EvalResult> per_seed;
        std::string seeds;
        for (const SeedResult& r : ci->second.seeds) {
          per_seed.push_back(r.split[sp]);
          absl::StrAppend(&seeds, seeds.empty() ? "" : ",", r.seed);
        }
        const auto ar = server::SummarizeSeeds(per_seed, server::CellMetric::kAverageSuccessRate);
        const auto mp = server::SummarizeSeeds(per_seed, server::CellMetric::kMasterPercentage);
        absl::StrAppendFormat(&s, "| %s | %s | %s | %s | %.1f | %.1f–%.1f | %.1f–%.1f | %.1f | %.1f–%.1f | %.1f–%.1f |\n",
                              MethodLabel(m), t, sp == 0 ? "train" : "test", seeds, 100 * ar.mean, 100 * ar.min,
                              100 * ar.max, 100 * ar.ci_low, 100 * ar.ci_high, 100 * mp.mean, 100 * mp.min,
                              100 * mp.max, 100 * mp.ci_low, 100 * mp.ci_high);
      }
    }
  }
  return s + "\n";
}

// Test AR per subcategory of the test split, mean and min–max over seeds.
std::string SubcategoriesMarkdown(const std::map<std::string, std::map<std::string, Cell>>& cells) {
  std::string s =
      "### Test AR per subcategory\n\nmean over seeds (min–max), %\n\n"
      "| method | task | subcategory | objects | AR | AR min–max |\n|---|---|---|---|---|---|\n";
  bool any = false;
  for (const auto& m : kMethods) {
    auto mi = cells.find(m);
    if (mi == cells.end()) continue;
    for (const auto& t : kTasks) {
      auto ci = mi->second.find(t);
      if (ci == mi->second.end()) continue;
      std::map<std::string, std::vector<double>> ar;
      std::map<std::string, int> objects;
      for (const SeedResult& r : ci->second.seeds) {
        for (const auto& sub : r.split[1].by_subcategory) {
          ar[sub.name].push_back(100 * sub.average_success_rate);
          objects[sub.name] = sub.objects;
        }
      }
      for (const auto& [sub, v] : ar) {
        double sum = 0;
        for (double x : v) sum += x;
        absl::StrAppendFormat(&s, "| %s | %s | %s | %d | %.1f | %.1f–%.1f |\n", MethodLabel(m), t, sub, objects[sub],
                              sum / static_cast<double>(v.size()), *std::min_element(v.begin(), v.end()),
                              *std::max_element(v.begin(), v.end()));
        any = true;
      }
    }
  }
  return any ? s + "\n" : std::string();
}

std::string TableMarkdown(const std::string& title, const std::vector<std::string>& rows,
                          const std::map<std::string, std::map<std::string, Cell>>& cells, bool ar,
                          const std::map<std::string, PaperRow>& paper) {
  std::string s = "### " + title + "\n\nmeasured (paper), %, train / test per task\n\n| method |";
  for (const auto& t : kTasks) absl::StrAppend(&s, " ", t, " train | ", t, " test |");
  s += "\n|---|";
  for (size_t i = 0; i < kTasks.size(); ++i) s += "---|---|";
  s += "\n";
  for (const auto& m : rows) {
    absl::StrAppend(&s, "| ", MethodLabel(m), " |");
    auto pm = paper.find(m);
    for (size_t ti = 0; ti < kTasks.size(); ++ti) {
      const Cell* c = nullptr;
      auto mi = cells.find(m);
      if (mi != cells.end()) {
        auto tj = mi->second.find(kTasks[ti]);
        if (tj != mi->second.end()) c = &tj->second;
      }
      for (int sp = 0; sp < 2; ++sp) {
        std::string cell = c ? absl::StrFormat("%.1f", ar ? c->ar[sp] : c->mp[sp]) : std::string("—");
        if (pm != paper.end()) absl::StrAppendFormat(&cell, " (%.1f)", pm->second.v[2 * ti + sp]);
        absl::StrAppend(&s, " ", cell, " |");
      }
    }
    s += "\n";
  }
  return s + "\n";
}

int WriteTables(const std::string& dir, bool print) {
  nlohmann::json meta = nlohmann::json::array();
  auto cells = ReadResults(dir, &meta);
  std::string md = "## Results of " + dir + "\n\n";
  md += TableMarkdown("Table 1: average success rate (AR)", {"rlafford", "no_cp", "multi_task"}, cells, true, PaperAr());
  md += TableMarkdown("Table 2: master percentage (MP)", {"rlafford", "no_cp", "multi_task"}, cells, false, PaperMp());
  md += TableMarkdown("Table 3: ablations, AR", {"rlafford", "no_mpr", "no_mpo", "two_stage"}, cells, true, PaperAr());
  md += TableMarkdown("Table 3b: ablations, MP", {"rlafford", "no_mpr", "no_mpo", "two_stage"}, cells, false, PaperMp());
  md += IntervalsMarkdown(cells);
  md += SubcategoriesMarkdown(cells);
  md += "### Runs\n\n| method | task | seed | budget s | train wall s | iterations | env steps | eval rounds x replicas"
        " | train / test objects |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : meta) {
    md += absl::StrFormat("| %s | %s | %d | %.0f | %.0f | %d | %d | %s | %d / %d |\n", r["method"].get<std::string>(),
                          r["task"].get<std::string>(), r["seed"].get<int>(), r["budget_s"].get<double>(),
                          r["train_wall_s"].get<double>(),
                          r["iterations"].get<int>(), r["env_steps"].get<int>(), r["eval"].get<std::string>(),
                          r["train_objects"].get<int>(), r["test_objects"].get<int>());
  }
  std::ofstream out(fs::path(dir) / "tables.md");
  out << md;
  if (print) std::cout << md;
  if (!out) {
    std::cerr << "e2eaffctl experiment: cannot write " << (fs::path(dir) / "tables.md").string() << "\n";
    return kExitFailure;
  }
  std::cerr << "[experiment] " << meta.size() << " results -> " << (fs::path(dir) / "tables.md").string() << "\n";
  return kExitOk;
}

// ---- figures

struct ObjectMapData {
  std::string id;
  geometry::Points points;
  std::vector<float> scores;
};

std::vector<ObjectMapData> ReadMaps(const fs::path& path) {
  std::vector<ObjectMapData> out;
  std::ifstream in(path);
  if (!in) return out;
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.contains("objects")) return out;
  for (const auto& o : j["objects"]) {
    ObjectMapData d;
    d.id = o.value("object_id", std::string());
    const auto xyz = o.value("points", std::vector<double>{});
    d.scores = o.value("scores", std::vector<float>{});
    for (size_t i = 0; i + 2 < xyz.size(); i += 3) d.points.emplace_back(xyz[i], xyz[i + 1], xyz[i + 2]);
    if (!d.points.empty() && d.points.size() == d.scores.size()) out.push_back(std::move(d));
  }
  return out;
}

void Blit(const viz::Image& src, viz::Image* dst, int x0, int y0) {
  for (int y = 0; y < src.height(); ++y)
    for (int x = 0; x < src.width(); ++x) dst->Set(x0 + x, y0 + y, src.at(x, y));
}

// A grid of pictures: rows x cols tiles of w x h under a title line.
absl::Status WriteGrid(const std::string& path, const std::string& title,
                       const std::vector<std::vector<std::pair<std::string, const ObjectMapData*>>>& rows) {
  const int w = 400, h = 300, head = 28;
  size_t cols = 0;
  for (const auto& r : rows) cols = std::max(cols, r.size());
  if (rows.empty() || cols == 0) return absl::NotFoundError("no maps to draw");
  viz::Image img(static_cast<int>(cols) * w, head + static_cast<int>(rows.size()) * h, viz::kWhite);
  viz::DrawText(&img, 8, 8, title, viz::kBlack, img.width() >= viz::TextWidth(title, 2) + 16 ? 2 : 1);
  for (size_t r = 0; r < rows.size(); ++r) {
    for (size_t c = 0; c < rows[r].size(); ++c) {
      const auto& [label, data] = rows[r][c];
      if (!data) continue;
      viz::CloudPictureOptions opt;
      opt.width = w;
      opt.height = h;
      opt.title = label;
      opt.view_dir = Eigen::Vector3d(1.0, 0.5, 0.4);
      auto pic = viz::RenderScoredCloud(data->points, data->scores, opt);
      if (!pic.ok()) return pic.status();
      Blit(*pic, &img, static_cast<int>(c) * w, head + static_cast<int>(r) * h);
    }
  }
  return viz::WritePng(path, img);
}

std::string RowTasks(const std::vector<std::string>& tasks) {
  std::string s;
  for (const auto& t : tasks) s += (s.empty() ? "" : ", ") + t;
  return s;
}

// The training run directories of a cell's seeds (s<seed>/train, and the
// layout before seeds as seed 1; a multi-task method's shared training).
std::vector<fs::path> SeedTrainDirs(const std::string& dir, const std::string& method, const std::string& task) {
  std::vector<fs::path> out;
  for (const fs::path& base : {fs::path(dir) / method / task, fs::path(dir) / method / "all_tasks"}) {
    if (fs::exists(base / "train" / "metrics.jsonl")) out.push_back(base / "train");
    for (const auto& [k, p] : SeedDirs(base))
      if (fs::exists(p / "train" / "metrics.jsonl")) out.push_back(p / "train");
    if (!out.empty()) break;
  }
  return out;
}

// (env steps, training success EMA of `task`) per iteration of one run.
std::vector<std::pair<double, double>> SuccessCurve(const fs::path& train_dir, const std::string& task) {
  std::vector<std::pair<double, double>> out;
  std::ifstream in(train_dir / "metrics.jsonl");
  std::string line;
  while (std::getline(in, line)) {
    const nlohmann::json r = nlohmann::json::parse(line, nullptr, false);
    if (!r.is_object()) continue;
    double y = r.value("mean_success_train", 0.0);
    if (r.contains("mean_success_by_task") && r["mean_success_by_task"].is_object())
      y = r["mean_success_by_task"].value(task, y);
    out.push_back({r.value("env_steps", 0.0), y});
  }
  return out;
}

// Per task, curves_<task>.png: each method's training success EMA against
// env steps, the mean over its seeds with the min–max band.
int WriteCurves(const std::string& dir) {
  int written = 0;
  for (const auto& t : kTasks) {
    std::vector<viz::LineSeries> series;
    for (const auto& m : kMethods) {
      std::vector<std::vector<std::pair<double, double>>> curves;
      for (const fs::path& p : SeedTrainDirs(dir, m, t)) {
        auto c = SuccessCurve(p, t);
        if (!c.empty()) curves.push_back(std::move(c));
      }
      if (curves.empty()) continue;
      viz::LineSeries ls;
      ls.name = absl::StrCat(MethodLabel(m), " (", curves.size(), curves.size() == 1 ? " seed)" : " seeds)");
      size_t n = 0;
      for (const auto& c : curves) n = std::max(n, c.size());
      for (size_t i = 0; i < n; ++i) {  // iteration i of every seed that reached it
        double x = 0, y = 0, lo = INFINITY, hi = -INFINITY;
        int k = 0;
        for (const auto& c : curves) {
          if (i >= c.size()) continue;
          x += c[i].first;
          y += c[i].second;
          lo = std::min(lo, c[i].second);
          hi = std::max(hi, c[i].second);
          ++k;
        }
        ls.x.push_back(x / k);
        ls.y.push_back(y / k);
        ls.band_low.push_back(lo);
        ls.band_high.push_back(hi);
      }
      series.push_back(std::move(ls));
    }
    if (series.empty()) continue;
    viz::LinePlotOptions o;
    o.width = 900;
    o.height = 500;
    o.title = t + ": training success (EMA), mean over seeds, band min-max";
    o.x_label = "environment steps";
    o.y_label = "success";
    o.y_min = 0;
    o.y_max = 1;
    auto img = viz::RenderLinePlot(series, o);
    const std::string path = (fs::path(dir) / ("curves_" + t + ".png")).string();
    if (!img.ok() || !viz::WritePng(path, *img).ok()) {
      std::cerr << "[experiment] no " << path << (img.ok() ? "" : ": " + std::string(img.status().message())) << "\n";
      continue;
    }
    std::cerr << "[experiment] " << path << "\n";
    ++written;
  }
  return written;
}

int WriteFigures(const std::string& dir) {
  // The lowest seed's maps (test split, else train); the layout before seeds too.
  auto maps_of = [&](const std::string& method, const std::string& task) {
    const fs::path cell = fs::path(dir) / method / task;
    std::vector<std::pair<int, fs::path>> candidates = {{-1, cell}};
    for (auto& seed_dir : SeedDirs(cell)) candidates.push_back(std::move(seed_dir));
    for (size_t i = 1; i <= candidates.size(); ++i) {
      const fs::path& c = candidates[i % candidates.size()].second;  // the seeds first, the old layout last
      auto m = ReadMaps(c / "eval_test" / "maps_test.json");
      if (m.empty()) m = ReadMaps(c / "eval_train" / "maps_train.json");
      if (!m.empty()) return m;
    }
    return std::vector<ObjectMapData>{};
  };
  std::map<std::string, std::vector<ObjectMapData>> ours, two;
  for (const auto& t : kTasks) {
    ours[t] = maps_of("rlafford", t);
    two[t] = maps_of("two_stage", t);
  }
  int rc = kExitOk;
  std::vector<std::vector<std::pair<std::string, const ObjectMapData*>>> fig4, fig5;
  std::vector<std::string> fig4_tasks, fig5_tasks;
  for (const auto& t : kTasks) {
    const auto& o = ours[t];
    if (o.empty()) continue;
    std::vector<std::pair<std::string, const ObjectMapData*>> row;
    for (size_t i = 0; i < std::min<size_t>(2, o.size()); ++i) row.push_back({o[i].id, &o[i]});
    fig4.push_back(row);
    fig4_tasks.push_back(t);
    if (!two[t].empty()) {
      const ObjectMapData* theirs = &two[t][0];
      for (const auto& x : two[t]) if (x.id == o[0].id) theirs = &x;
      fig5_tasks.push_back(t);
      fig5.push_back({{"ours: " + o[0].id, &o[0]}, {"two stage: " + theirs->id, theirs}});
    }
  }
  const std::string f4 = (fs::path(dir) / "fig4_affordance_maps.png").string();
  const std::string f5 = (fs::path(dir) / "fig5_vs_two_stage.png").string();
  if (auto st = WriteGrid(f4, "Fig. 4: affordance maps of this method, rows " + RowTasks(fig4_tasks), fig4); st.ok()) {
    std::cerr << "[experiment] " << f4 << "\n";
  } else {
    std::cerr << "[experiment] no Fig. 4: " << st.message() << "\n";
    rc = kExitFailure;
  }
  if (auto st = WriteGrid(f5, "Fig. 5: this method vs two stage, rows " + RowTasks(fig5_tasks), fig5); st.ok()) {
    std::cerr << "[experiment] " << f5 << "\n";
  } else {
    std::cerr << "[experiment] no Fig. 5: " << st.message() << "\n";
  }
  WriteCurves(dir);
  return rc;
}

// ---- status

// A process that exists and is not a zombie (a killed runner whose parent
// has not reaped it still answers kill(pid, 0)).
bool ProcessAlive(int64_t pid) {
  if (pid <= 0 || (kill(static_cast<pid_t>(pid), 0) != 0 && errno != EPERM)) return false;
  std::ifstream stat(absl::StrCat("/proc/", pid, "/stat"));
  std::string line;
  if (!std::getline(stat, line)) return true;  // no procfs: trust kill()
  const size_t paren = line.rfind(')');
  return paren == std::string::npos || paren + 2 >= line.size() || line[paren + 2] != 'Z';
}

std::string Duration(double s) {
  if (s < 0) return "?";
  if (s < 60) return absl::StrFormat("%.0f s", s);
  const int64_t m = static_cast<int64_t>(s / 60 + 0.5);
  return m >= 60 ? absl::StrFormat("%d h %02d min", m / 60, m % 60) : absl::StrFormat("%d min", m);
}

// What a cell's training has done and has left, from its run directory.
struct TrainProgress {
  bool started = false;
  int64_t iteration = 0, env_steps = 0, max_iterations = 0;
  double wall_s = 0, budget_s = 0;
  double SecondsLeft() const {
    if (max_iterations > 0 && iteration > 0) return (max_iterations - iteration) * wall_s / iteration;
    if (budget_s > 0) return std::max(0.0, budget_s - wall_s);
    return -1;
  }
  // The whole training's wall time at its rate so far (-1: no estimate).
  double SecondsInAll() const {
    const double left = SecondsLeft();
    return left < 0 ? -1 : wall_s + left;
  }
};

TrainProgress ReadProgress(const fs::path& train_dir) {
  TrainProgress p;
  const nlohmann::json cfg = ReadJsonObject((train_dir / "config.json").string());
  if (cfg.contains("server") && cfg["server"].is_object()) {
    p.max_iterations = cfg["server"].value("max_iterations", int64_t{0});
    p.budget_s = cfg["server"].value("time_budget_s", 0.0);
  }
  if (!fs::exists(train_dir / "metrics.jsonl")) return p;
  const nlohmann::json last = LastMetricsRow((train_dir / "metrics.jsonl").string());
  p.started = true;
  p.iteration = last.value("iteration", int64_t{0});
  p.env_steps = last.value("env_steps", int64_t{0});
  p.wall_s = last.value("wall_seconds", 0.0);
  return p;
}

int ShowStatus(const std::string& dir) {
  const nlohmann::json grid = ReadJsonObject((fs::path(dir) / "grid.json").string());
  if (!grid.contains("cells") || !grid["cells"].is_array()) {
    std::cerr << "e2eaffctl experiment status: " << (fs::path(dir) / "grid.json").string()
              << " is missing or unreadable (not an experiment directory, or one from before grid records)\n";
    return kExitUsage;
  }
  struct Row {
    std::string method, task, state, progress;
    int seed = 1;
    double left_s = -1;
  };
  std::vector<Row> rows;
  double done_train_s = 0, done_eval_s = 0, started_total_s = -1;
  int done = 0;
  for (const auto& c : grid["cells"]) {
    Row r;
    r.method = c.value("method", "");
    r.task = c.value("task", "");
    r.seed = c.value("seed", 1);
    const fs::path cell = CellDir(dir, r.method, r.task, r.seed);
    const nlohmann::json result = ReadJsonObject((cell / "result.json").string());
    if (result.contains("train") && result.contains("test")) {
      r.state = "done";
      r.progress = absl::StrFormat("%d iterations, %d env steps", result.value("iterations", 0),
                                   result.value("env_steps", int64_t{0}));
      r.left_s = 0;
      ++done;
      done_train_s += result.value("train_wall_s", 0.0);
      for (const char* sp : {"train", "test"}) done_eval_s += result[sp].value("wall_seconds", 0.0);
      rows.push_back(r);
      continue;
    }
    const nlohmann::json claim = ReadJsonObject((cell / "running.json").string());
    const bool running = ProcessAlive(claim.value("pid", int64_t{0}));
    const fs::path shared_train = fs::path(dir) / r.method / "all_tasks" / absl::StrCat("s", r.seed) / "train";
    const TrainProgress p = ReadProgress(fs::exists(shared_train) ? shared_train : cell / "train");
    r.state = running ? "running" : p.started ? "interrupted" : "not started";
    if (p.started) {
      r.progress = p.max_iterations > 0 ? absl::StrFormat("iteration %d of %d, %d env steps", p.iteration,
                                                          p.max_iterations, p.env_steps)
                                        : absl::StrFormat("iteration %d, %d env steps, %.0f s", p.iteration,
                                                          p.env_steps, p.wall_s);
      r.left_s = p.SecondsLeft();
      if (p.SecondsInAll() >= 0) started_total_s = p.SecondsInAll();
    }
    rows.push_back(r);
  }
  // Cells not started: as long as the finished ones took on average, else
  // a started cell's projected training time, else the budget.
  const double budget = grid.value("budget_s", 0.0);
  const double per_cell_eval = done > 0 ? done_eval_s / done : 0;
  const double per_cell = done > 0                 ? done_train_s / done + per_cell_eval
                          : started_total_s >= 0 ? started_total_s
                          : budget > 0           ? budget
                                                 : -1;
  double left = 0;
  bool unknown = false;
  std::map<std::string, int> counts;
  std::cout << absl::StrFormat("%-12s %-12s %4s  %-12s %-44s %s\n", "method", "task", "seed", "state", "progress",
                               "time left");
  for (Row& r : rows) {
    if (r.state == "not started") r.left_s = per_cell;
    else if (r.state != "done" && r.left_s >= 0) r.left_s += per_cell_eval;
    ++counts[r.state];
    if (r.left_s < 0) unknown = true;
    else left += r.left_s;
    std::cout << absl::StrFormat("%-12s %-12s %4d  %-12s %-44s %s\n", r.method, r.task, r.seed, r.state, r.progress,
                                 r.state == "done" ? "" : Duration(r.left_s));
  }
  std::cout << absl::StrFormat("%d cells: %d done, %d running, %d interrupted, %d not started; about %s left%s\n",
                               rows.size(), counts["done"], counts["running"], counts["interrupted"],
                               counts["not started"], Duration(left),
                               unknown ? " (and cells with no estimate)" : "")
            << "(cells run one after another; a rerun of `experiment run` continues the interrupted ones)\n";
  return kExitOk;
}

}  // namespace

void RegisterExperimentCommand(CLI::App& app, Action* action) {
  static RunFlags rf;
  static std::string table_dir, fig_dir, status_dir;
  CLI::App* exp = app.add_subcommand("experiment", "train and evaluate the paper's methods; tables and figures");
  exp->require_subcommand(1);
  CLI::App* run = exp->add_subcommand("run", "train + evaluate (method, task) pairs, then write tables and figures");
  run->add_option("--preset", rf.preset, "experiment preset (configs/experiments/*.json)")->capture_default_str();
  run->add_option("--method", rf.method,
                  "rlafford|no_cp|no_mpr|no_mpo|two_stage|multi_task, a comma list, or all")->capture_default_str();
  run->add_option("--task", rf.task, "close_door|open_door|push_drawer|pull_drawer, a comma list, or all")
      ->capture_default_str();
  run->add_option("--budget-s", rf.budget_s, "training wall-clock budget per run (default: the preset's)");
  run->add_option("--eval-rounds", rf.eval_rounds, "evaluation rounds (default: the preset's)")->check(CLI::Range(1, 1000));
  run->add_option("--eval-replicas", rf.eval_replicas, "evaluation replicas (default: the preset's)")
      ->check(CLI::Range(1, 1024));
  run->add_option("--set", rf.overrides, "extra training config override path=value (repeatable)");
  run->add_option("--out", rf.out, "experiment directory")->required();
  run->add_option("--seeds", rf.seeds, "training seeds, a comma list (default: the preset's seeds, else 1)");
  run->add_flag("--force", rf.force, "redo runs whose result.json exists");
  run->add_flag("--no-figures", rf.no_figures, "skip the figures");
  run->callback([action] { *action = [] { return RunExperiment(rf); }; });
  CLI::App* table = exp->add_subcommand("table", "Tables 1-3 (markdown) of an experiment directory -> DIR/tables.md");
  table->add_option("dir", table_dir, "experiment directory")->required();
  table->callback([action] { *action = [] { return WriteTables(table_dir, true); }; });
  CLI::App* status = exp->add_subcommand("status", "which cells of an experiment directory are done, running, left");
  status->add_option("dir", status_dir, "experiment directory")->required();
  status->callback([action] { *action = [] { return ShowStatus(status_dir); }; });
  CLI::App* figs = exp->add_subcommand("figures", "Fig. 4 / Fig. 5 style affordance-map pictures -> DIR/*.png");
  figs->add_option("dir", fig_dir, "experiment directory")->required();
  figs->callback([action] { *action = [] { return WriteFigures(fig_dir); }; });
}

}  // namespace e2eaff::cli
