// e2eaffctl experiment run | table | figures: the paper's experiments
// (method.md §10) on this system — per (method, task): train with
// e2eaff-server --spawn-workers for a budget, evaluate the final checkpoint on
// the train and test splits (Admin.Evaluate of an evaluation server), write
// result.json; then Tables 1–3 in markdown and Fig. 4 / Fig. 5 style
// affordance-map pictures. Presets: configs/experiments/*.json (docs/EVALUATION.md).
//
// Layout of an experiment directory:
//   OUT/<method>/<task>/train/       the training run (config.json, checkpoints, metrics.jsonl, server.log)
//   OUT/<method>/<task>/eval_<split>/ evaluation server run (eval_<split>.json, maps_<split>.json, server.log)
//   OUT/<method>/<task>/result.json  {method, task, budget, iterations, env_steps, train: {...}, test: {...}}
//   OUT/<method>/all_tasks/train/    a multi-task method's one training (its overrides name tasks=);
//                                    each OUT/<method>/<task>/ then holds only that task's evaluations
//   OUT/tables.md, OUT/fig4_affordance_maps.png, OUT/fig5_vs_two_stage.png
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/command.h"
#include "cli/local_runs.h"
#include "server/task_names.h"
#include "viz/cloud_picture.h"
#include "viz/draw.h"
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
                                              "time_budget_s", "workers", "eval", "methods"};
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
  } catch (const nlohmann::json::exception& ex) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", ex.what()));
  }
  for (auto& [t, f] : p.task_configs) {
    if (std::find(kTasks.begin(), kTasks.end(), t) == kTasks.end())
      return absl::InvalidArgumentError(absl::StrCat(path, ": task_configs: unknown task '", t, "'"));
  }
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
  int failures = 0;
  // Shared trainings (multi-task methods), by method: checkpoint and result fields.
  std::map<std::string, absl::StatusOr<std::pair<std::string, nlohmann::json>>> shared;
  for (const auto& t : tasks) {
    for (const auto& m : methods) {
      const fs::path dir = fs::path(f.out) / m / t;
      if (fs::exists(dir / "result.json") && !f.force) {
        std::cerr << "[experiment] " << m << " / " << t << ": " << (dir / "result.json").string()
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
      sets.insert(sets.end(), f.overrides.begin(), f.overrides.end());
      if (budget > 0) sets.push_back(absl::StrCat("server.time_budget_s=", budget));
      const fs::path train_dir = multi ? fs::path(f.out) / m / "all_tasks" / "train" : dir / "train";
      absl::StatusOr<std::pair<std::string, nlohmann::json>> trained = absl::UnknownError("not trained");
      // A finished multi-task training is kept in training.json beside it, so
      // a rerun evaluates the remaining tasks on the same checkpoint.
      const fs::path shared_record = train_dir.parent_path() / "training.json";
      if (multi && !shared.count(m) && !f.force && fs::exists(shared_record)) {
        const nlohmann::json rec = ReadJsonObject(shared_record.string());
        const std::string ck = rec.value("checkpoint", std::string());
        if (!ck.empty() && fs::exists(ck)) {
          std::cerr << "[experiment] " << m << " / all tasks: " << shared_record.string()
                    << " records the finished training (--force to retrain)\n";
          shared.emplace(m, std::make_pair(ck, rec));
        }
      }
      if (multi && shared.count(m)) {
        trained = shared.at(m);
      } else {
        trained = TrainRun(m, multi ? "all tasks" : t, base, sets, train_dir, budget, preset->workers);
        if (multi) {
          shared.emplace(m, trained);
          if (trained.ok()) std::ofstream(shared_record) << trained->second.dump(2) << "\n";
        }
      }
      if (!trained.ok()) {
        std::cerr << "[experiment] " << m << " / " << t << ": " << trained.status().message() << "\n";
        ++failures;
        continue;
      }
      const std::string& ckpt = trained->first;
      nlohmann::json result = trained->second;
      result["method"] = m;
      result["task"] = t;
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
        std::cerr << "[experiment] " << m << " / " << t << ": " << recorded.status().message() << "\n";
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
        std::cerr << "[experiment] " << m << " / " << t << ": evaluating " << ckpt << " on " << split << "\n";
        auto r = RunLocalEvaluation(eo);
        if (!r.ok()) {
          std::cerr << "[experiment] " << m << " / " << t << " " << split << ": " << r.status().message() << "\n";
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
      std::ofstream(dir / "result.json") << result.dump(2) << "\n";
    }
  }
  WriteTables(f.out, true);
  if (!f.no_figures) WriteFigures(f.out);
  return failures == 0 ? kExitOk : kExitFailure;
}

// ---- tables

struct Cell {
  bool have = false;
  double ar[2] = {0, 0}, mp[2] = {0, 0};  // train, test
};

std::map<std::string, std::map<std::string, Cell>> ReadResults(const std::string& dir, nlohmann::json* meta) {
  std::map<std::string, std::map<std::string, Cell>> cells;  // method -> task
  std::error_code ec;
  for (const auto& m : fs::directory_iterator(dir, ec)) {
    if (!m.is_directory()) continue;
    for (const auto& t : fs::directory_iterator(m.path(), ec)) {
      std::ifstream in(t.path() / "result.json");
      if (!in) continue;
      nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
      if (j.is_discarded() || !j.contains("train") || !j.contains("test")) continue;
      auto tr = server::EvalResultFromJson(j["train"]);
      auto te = server::EvalResultFromJson(j["test"]);
      if (!tr.ok() || !te.ok()) continue;
      Cell c;
      c.have = true;
      c.ar[0] = 100 * tr->average_success_rate;
      c.ar[1] = 100 * te->average_success_rate;
      c.mp[0] = 100 * tr->master_percentage;
      c.mp[1] = 100 * te->master_percentage;
      const std::string method = j.value("method", m.path().filename().string());
      const std::string task = j.value("task", t.path().filename().string());
      cells[method][task] = c;
      (*meta).push_back({{"method", method}, {"task", task}, {"budget_s", j.value("budget_s", 0.0)},
                         {"iterations", j.value("iterations", 0)}, {"env_steps", j.value("env_steps", 0)},
                         {"train_wall_s", j.value("train_wall_s", 0.0)},
                         {"eval", absl::StrCat(j.value("eval_rounds", 0), "x", j.value("eval_replicas", 0))},
                         {"train_objects", tr->objects.size()}, {"test_objects", te->objects.size()}});
    }
  }
  return cells;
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
  md += "### Runs\n\n| method | task | budget s | train wall s | iterations | env steps | eval rounds x replicas | train / test objects |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : meta) {
    md += absl::StrFormat("| %s | %s | %.0f | %.0f | %d | %d | %s | %d / %d |\n", r["method"].get<std::string>(),
                          r["task"].get<std::string>(), r["budget_s"].get<double>(), r["train_wall_s"].get<double>(),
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

int WriteFigures(const std::string& dir) {
  auto maps_of = [&](const std::string& method, const std::string& task) {
    auto m = ReadMaps(fs::path(dir) / method / task / "eval_test" / "maps_test.json");
    if (m.empty()) m = ReadMaps(fs::path(dir) / method / task / "eval_train" / "maps_train.json");
    return m;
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
  return rc;
}

}  // namespace

void RegisterExperimentCommand(CLI::App& app, Action* action) {
  static RunFlags rf;
  static std::string table_dir, fig_dir;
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
  run->add_flag("--force", rf.force, "redo runs whose result.json exists");
  run->add_flag("--no-figures", rf.no_figures, "skip the figures");
  run->callback([action] { *action = [] { return RunExperiment(rf); }; });
  CLI::App* table = exp->add_subcommand("table", "Tables 1-3 (markdown) of an experiment directory -> DIR/tables.md");
  table->add_option("dir", table_dir, "experiment directory")->required();
  table->callback([action] { *action = [] { return WriteTables(table_dir, true); }; });
  CLI::App* figs = exp->add_subcommand("figures", "Fig. 4 / Fig. 5 style affordance-map pictures -> DIR/*.png");
  figs->add_option("dir", fig_dir, "experiment directory")->required();
  figs->callback([action] { *action = [] { return WriteFigures(fig_dir); }; });
}

}  // namespace e2eaff::cli
