// Checkpoints: Save / Load / LoadPolicy and the sections they read and write.
#include <algorithm>
#include <filesystem>
#include <functional>
#include <sstream>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "learner/trainer_impl.h"

namespace e2eaff::learner {

absl::StatusOr<Sections> Trainer::Impl::Serialize() const {
  Sections sec;
  sec["config"] = cfg.ToJson().dump();
  std::ostringstream rs;
  rs << rng;
  std::ostringstream lrs;
  lrs << learn_rng;
  nlohmann::json meta = {{"iteration", iteration},   {"env_steps", env_steps},
                         {"model_version", model_version}, {"stage", static_cast<int>(stage)},
                         {"ppo_lr", ppo_lr},         {"hashes", hashes},
                         {"rng", rs.str()},          {"num_objects", objects.size()},
                         {"learn_rng", lrs.str()},
                         {"task_reward_sum", task_reward_sum}, {"task_reward_rows", task_reward_rows}};
  std::vector<std::string> ids;
  for (const auto& o : objects) ids.push_back(o.id);
  meta["object_ids"] = ids;
  sec["meta"] = meta.dump();
  torch::serialize::OutputArchive ar;
  torch::serialize::OutputArchive a1, a2, a3, a4;
  cp_learn->save(a1);
  ac->save(a2);
  cp_opt->save(a3);
  ac_opt->save(a4);
  ar.write("cp", a1);
  ar.write("ac", a2);
  ar.write("cp_opt", a3);
  ar.write("ac_opt", a4);
  if (ac_weight_ema) {  // mid warm start with variant.warm_start_weight_ema
    torch::serialize::OutputArchive a5;
    ac_weight_ema->save(a5);
    ar.write("ac_weight_ema", a5);
  }
  if (ac_eval_ema) {  // ppo.eval_weight_ema (kEvalAverageArchive)
    torch::serialize::OutputArchive a7;
    ac_eval_ema->save(a7);
    ar.write(kEvalAverageArchive, a7);
  }
  if (demo_replay) {  // variant.demo_replay_capacity
    torch::serialize::OutputArchive a6;
    demo_replay->Save(&a6);
    ar.write("demo_replay", a6);
  }
  {
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    ar.write("torch_rng", gen.get_state());
  }
  std::ostringstream ts;
  ar.save_to(ts);
  sec["torch"] = ts.str();
  BinaryWriter bw;
  bw.Pod<uint64_t>(buffers.size());
  for (const auto& b : buffers) {
    std::vector<float> flat;
    for (const auto& r : b.records())
      flat.insert(flat.end(), {r.position_in_part.x(), r.position_in_part.y(), r.position_in_part.z(), r.reward});
    bw.Vec(flat);
  }
  sec["buffers"] = bw.data();
  BinaryWriter mw;
  mw.Pod<uint64_t>(maps.size());
  for (const auto& m : maps) mw.Vec(m);
  sec["maps"] = mw.data();
  BinaryWriter sw;
  sw.Pod<uint64_t>(slots.size());
  for (const auto& [id, s] : slots) {
    sw.Pod(id); sw.Pod(s.object); sw.Pod<uint8_t>(s.recording); sw.Pod<uint8_t>(s.waiting);
    sw.Pod(s.success_ema); sw.Pod(s.count);
    sw.Vec(s.cloud); sw.Vec(s.state); sw.Vec(s.action); sw.Vec(s.mean); sw.Vec(s.logp); sw.Vec(s.value);
    sw.Vec(s.reward); sw.Vec(s.done);
  }
  sec["slots"] = sw.data();
  // Added with the overlapped schedule; a checkpoint without it loads with
  // every stored sample taken as acted by the checkpoint's policy.
  BinaryWriter vw;
  vw.Pod<uint64_t>(slots.size());
  for (const auto& [id, s] : slots) {
    vw.Pod(id);
    vw.Pod<uint8_t>(s.dormant);
    vw.Vec(s.log_std);
    std::vector<float> version(s.version.begin(), s.version.end());
    vw.Vec(version);
  }
  sec["slot_policies"] = vw.data();
  // Added with the scripted warm start; absent = no scripted samples.
  BinaryWriter xw;
  xw.Pod<uint64_t>(slots.size());
  for (const auto& [id, s] : slots) {
    xw.Pod(id);
    xw.Vec(s.scripted);
  }
  sec["slot_scripted"] = xw.data();
  // Added with the auxiliary behaviour-cloning term; absent = no labels.
  BinaryWriter lw;
  lw.Pod<uint64_t>(slots.size());
  for (const auto& [id, s] : slots) {
    lw.Pod(id);
    lw.Vec(s.labelled);
    lw.Vec(s.label);
  }
  sec["slot_labels"] = lw.data();
  // Added with CpTrainingConfig::success_signal; absent = no step of a
  // running episode has succeeded yet.
  BinaryWriter ew;
  ew.Pod<uint64_t>(slots.size());
  for (const auto& [id, s] : slots) {
    ew.Pod(id);
    ew.Pod<uint8_t>(s.episode_succeeded);
  }
  sec["slot_episodes"] = ew.data();
  return sec;
}

// Checks that `sec` has `sections` and that its configuration equals this
// trainer's, except for settings that may differ on load: placement,
// threads, chunking (float summation order only), checkpoint retention and
// `more_ppo_exclusions`. Returns the parsed "meta" section.
absl::StatusOr<nlohmann::json> Trainer::Impl::CheckCheckpoint(const Sections& sec, const std::string& path,
                                               std::initializer_list<const char*> sections,
                                               std::initializer_list<const char*> more_ppo_exclusions) const {
  for (const char* k : sections)
    if (!sec.count(k)) return absl::DataLossError(absl::StrCat(path, ": missing section \"", k, "\""));
  nlohmann::json fc = nlohmann::json::parse(sec.at("config"), nullptr, false);
  nlohmann::json meta = nlohmann::json::parse(sec.at("meta"), nullptr, false);
  if (fc.is_discarded() || meta.is_discarded()) return absl::DataLossError(absl::StrCat(path, ": bad JSON section"));
  // Through the parser, so that a key added after the file was written
  // compares at its default (a file from before the option existed loads).
  if (auto parsed = LearnerConfig::FromJson(fc); parsed.ok()) fc = parsed->ToJson();
  nlohmann::json mine = cfg.ToJson();
  // Forking a warm start: up to its end, the settings of what follows it
  // (handoff_lr, bc_aux_coef) and its length have had no effect (without
  // DAgger, whose share depends on the length), so a run resumed from such a
  // file with other values equals an uninterrupted run with those values.
  if (meta.is_object() && fc.contains("variant") && fc["variant"].is_object() && mine["variant"].is_object()) {
    nlohmann::json& theirs = fc["variant"];
    const nlohmann::json& own = mine["variant"];
    const int64_t at = meta.value("iteration", int64_t{0});
    const int64_t n_theirs = theirs.value("warm_start_iterations", int64_t{0});
    const int64_t n_own = own.value("warm_start_iterations", int64_t{0});
    if (n_theirs > 0 && n_own > 0 && at <= std::min(n_theirs, n_own) && !theirs.value("warm_start_dagger", false) &&
        !own.value("warm_start_dagger", false)) {
      // demo_replay_coef weighs the warm start's replayed rows when either side clones from the replay.
      const bool replay_cloning =
          theirs.value("warm_start_replay_batch", 0) > 0 || own.value("warm_start_replay_batch", 0) > 0;
      for (const char* k : {"warm_start_iterations", "handoff_lr", "handoff_critic_iterations", "handoff_minibatches",
                            "handoff_epochs", "bc_aux_coef", "demo_replay_coef", "demo_replay_batch"})
        if (own.contains(k) && !(replay_cloning && std::string_view(k) == "demo_replay_coef")) theirs[k] = own[k];
      // PPO settings that only PPO samples use: the warm start's scripted
      // minibatches have KL 0 (the lr rule leaves lr as it is) and no ratio.
      if (fc.contains("ppo") && fc["ppo"].is_object() && mine.contains("ppo") && mine["ppo"].is_object()) {
        for (const char* k : {"clip", "adaptive_kl", "kl_high", "kl_low", "lr_factor", "lr_min", "lr_max"})
          if (mine["ppo"].contains(k)) fc["ppo"][k] = mine["ppo"][k];
      }
      // The critic's settings did shape the warm start (its value loss
      // trains the shared backbone), so a fork that changes them is an
      // experiment from the file's cloned policy, not an uninterrupted run;
      // allowed at the warm start's end only. Deserialize converts the
      // critic and the stored segment to the new reward_scale.
      if (at == n_theirs && at == n_own && fc.contains("ppo") && fc["ppo"].is_object() &&
          fc.contains("actor_critic") && fc["actor_critic"].is_object()) {
        meta["file_reward_scale"] = fc["ppo"].value("reward_scale", 1.0);
        fc["ppo"]["reward_scale"] = mine["ppo"]["reward_scale"];
        fc["actor_critic"]["critic_backbone_grad"] = mine["actor_critic"]["critic_backbone_grad"];
        for (const char* k : {"minibatches", "epochs"})  // how PPO splits its batch (the cloning used them too)
          if (mine["ppo"].contains(k)) fc["ppo"][k] = mine["ppo"][k];
        // The exploration std PPO starts from (behaviour cloning trains the
        // mean only; with entropy_coef 0 the log-std is still the initial one).
        if (fc["ppo"].value("entropy_coef", 0.0) == 0.0 && mine["ppo"].value("entropy_coef", 0.0) == 0.0) {
          meta["file_init_log_std"] = fc["actor_critic"].value("init_log_std", 0.0);
          fc["actor_critic"]["init_log_std"] = mine["actor_critic"]["init_log_std"];
        }
      }
    }
  }
  for (nlohmann::json* j : {&fc, &mine}) {
    for (const char* k : {"threads", "update_threads", "device", "checkpoint"}) j->erase(k);
    if (j->contains("ppo") && (*j)["ppo"].is_object()) {
      // eval_weight_ema: an output only (the average never acts or trains).
      for (const char* k : {"act_chunk", "micro_batch", "micro_batch_threads", "lag_correction", "eval_weight_ema"})
        (*j)["ppo"].erase(k);
      for (const char* k : more_ppo_exclusions) (*j)["ppo"].erase(k);
    }
  }
  if (fc != mine) {
    std::string key = "?";
    for (auto it = mine.begin(); it != mine.end(); ++it)
      if (!fc.contains(it.key()) || fc[it.key()] != it.value()) { key = it.key(); break; }
    return absl::FailedPreconditionError(
        absl::StrCat(path, ": configuration differs from this trainer's (first at \"", key, "\")"));
  }
  return meta;
}

absl::Status Trainer::Impl::Deserialize(const Sections& sec, const std::string& path) {
  if (pending) return absl::FailedPreconditionError(absl::StrCat(path, ": cannot load while an update is in flight"));
  const nlohmann::json head = sec.count("meta") ? nlohmann::json::parse(sec.at("meta"), nullptr, false) : nlohmann::json();
  if (head.is_object() && head.value("policy_only", false)) {
    return absl::FailedPreconditionError(absl::StrCat(
        path, ": a policy-only export (networks and configuration, no optimiser or rollout state): it can be "
              "evaluated or served, not resumed; resume from the training run's checkpoints/"));
  }
  auto checked = CheckCheckpoint(sec, path, {"config", "meta", "torch", "buffers", "maps", "slots"}, {});
  if (!checked.ok()) return checked.status();
  nlohmann::json& meta = *checked;
  if (!meta.contains("hashes") || meta["hashes"].get<std::vector<std::string>>() != hashes)
    return absl::FailedPreconditionError(absl::StrCat(path, ": catalogue hashes differ from this trainer's"));
  if (meta.value("num_objects", size_t{0}) != objects.size())
    return absl::FailedPreconditionError(absl::StrCat(path, ": object count differs"));
  // Binary sections.
  std::vector<ContactBuffer> nb;
  {
    BinaryReader r(sec.at("buffers"), path + " buffers");
    uint64_t n = 0;
    absl::Status st = r.Pod(&n);
    if (!st.ok()) return st;
    if (n != objects.size()) return absl::DataLossError(absl::StrCat(path, ": buffer count mismatch"));
    for (uint64_t i = 0; i < n; ++i) {
      ContactBuffer b(cfg.contact_buffer.capacity);
      std::vector<float> flat;
      if (!(st = r.Vec(&flat)).ok()) return st;
      if (flat.size() % 4 != 0 || static_cast<int>(flat.size() / 4) > b.capacity())
        return absl::DataLossError(absl::StrCat(path, ": buffer ", i, " has a bad size"));
      for (size_t k = 0; k < flat.size(); k += 4)
        b.mutable_records().push_back({Eigen::Vector3f(flat[k], flat[k + 1], flat[k + 2]), flat[k + 3]});
      nb.push_back(std::move(b));
    }
  }
  std::vector<std::vector<float>> nm;
  {
    BinaryReader r(sec.at("maps"), path + " maps");
    uint64_t n = 0;
    absl::Status st = r.Pod(&n);
    if (!st.ok()) return st;
    if (n != objects.size()) return absl::DataLossError(absl::StrCat(path, ": map count mismatch"));
    nm.resize(n);
    for (uint64_t i = 0; i < n; ++i)
      if (!(st = r.Vec(&nm[i])).ok()) return st;
  }
  std::map<int32_t, SlotRecord> ns;
  {
    BinaryReader r(sec.at("slots"), path + " slots");
    uint64_t n = 0;
    absl::Status st = r.Pod(&n);
    if (!st.ok()) return st;
    for (uint64_t i = 0; i < n; ++i) {
      int32_t id;
      SlotRecord s;
      uint8_t rec = 0, wait = 0;
      for (absl::Status x : {r.Pod(&id), r.Pod(&s.object), r.Pod(&rec), r.Pod(&wait), r.Pod(&s.success_ema),
                             r.Pod(&s.count), r.Vec(&s.cloud), r.Vec(&s.state), r.Vec(&s.action), r.Vec(&s.mean),
                             r.Vec(&s.logp), r.Vec(&s.value), r.Vec(&s.reward), r.Vec(&s.done)})
        if (!x.ok()) return x;
      if (s.object < 0 || s.object >= static_cast<int>(objects.size()))
        return absl::DataLossError(absl::StrCat(path, ": slot ", id, " has a bad object index"));
      s.recording = rec;
      s.waiting = wait;
      ns[id] = std::move(s);
    }
  }
  // Per-slot sections added after "slots": a count, then per slot its id
  // and fields; an absent section leaves the defaults.
  auto per_slot = [&](const char* name, const std::function<absl::Status(BinaryReader&, SlotRecord&, int32_t)>& read)
      -> absl::Status {
    if (!sec.count(name)) return absl::OkStatus();
    BinaryReader r(sec.at(name), absl::StrCat(path, " ", name));
    uint64_t n = 0;
    if (absl::Status st = r.Pod(&n); !st.ok()) return st;
    for (uint64_t i = 0; i < n; ++i) {
      int32_t id = 0;
      if (absl::Status st = r.Pod(&id); !st.ok()) return st;
      auto it = ns.find(id);
      if (it == ns.end()) return absl::DataLossError(absl::StrCat(path, ": ", name, " names unknown slot ", id));
      if (absl::Status st = read(r, it->second, id); !st.ok()) return st;
    }
    return absl::OkStatus();
  };
  absl::Status st = per_slot("slot_policies", [&](BinaryReader& r, SlotRecord& s, int32_t id) -> absl::Status {
    uint8_t dormant = 0;
    std::vector<float> ls, version;
    for (absl::Status x : {r.Pod(&dormant), r.Vec(&ls), r.Vec(&version)})
      if (!x.ok()) return x;
    if (ls.size() != s.action.size() || version.size() * A != ls.size())
      return absl::DataLossError(absl::StrCat(path, ": slot_policies of slot ", id, " do not match its slot"));
    s.dormant = dormant != 0;
    s.log_std = std::move(ls);
    s.version.assign(version.begin(), version.end());
    return absl::OkStatus();
  });
  if (!st.ok()) return st;
  // Added with the scripted warm start.
  st = per_slot("slot_scripted", [&](BinaryReader& r, SlotRecord& s, int32_t id) -> absl::Status {
    std::vector<float> scripted;
    if (absl::Status x = r.Vec(&scripted); !x.ok()) return x;
    if (scripted.size() != static_cast<size_t>(s.count))
      return absl::DataLossError(absl::StrCat(path, ": slot_scripted of slot ", id, " does not match its slot"));
    s.scripted = std::move(scripted);
    return absl::OkStatus();
  });
  if (!st.ok()) return st;
  st = per_slot("slot_labels", [&](BinaryReader& r, SlotRecord& s, int32_t id) -> absl::Status {
    std::vector<float> labelled, label;
    for (absl::Status x : {r.Vec(&labelled), r.Vec(&label)})
      if (!x.ok()) return x;
    if (labelled.size() != static_cast<size_t>(s.count) || label.size() != labelled.size() * A)
      return absl::DataLossError(absl::StrCat(path, ": slot_labels of slot ", id, " do not match its slot"));
    s.labelled = std::move(labelled);
    s.label = std::move(label);
    return absl::OkStatus();
  });
  if (!st.ok()) return st;
  st = per_slot("slot_episodes", [&](BinaryReader& r, SlotRecord& s, int32_t) -> absl::Status {
    uint8_t succeeded = 0;
    if (absl::Status x = r.Pod(&succeeded); !x.ok()) return x;
    s.episode_succeeded = succeeded != 0;
    return absl::OkStatus();
  });
  if (!st.ok()) return st;
  for (auto& [id, s] : ns) {  // older files: no scripted samples, no labels
    s.scripted.resize(s.count, 0.f);
    s.labelled.resize(s.count, 0.f);
    s.label.resize(static_cast<size_t>(s.count) * A, 0.f);
  }
  const bool old_format = !sec.count("slot_policies");
  // Torch state into fresh modules; commit only when everything loaded.
  ContactPredictor ncp(cfg.contact_predictor);
  ActorCritic nac(cfg.actor_critic, P, S);
  torch::serialize::InputArchive ar;
  const std::string& tb = sec.at("torch");
  ar.load_from(tb.data(), tb.size(), device);
  torch::serialize::InputArchive a1, a2, a3, a4;
  ar.read("cp", a1);
  ar.read("ac", a2);
  ar.read("cp_opt", a3);
  ar.read("ac_opt", a4);
  ncp->load(a1);
  nac->load(a2);
  if (const double file_scale = meta.value("file_reward_scale", double{cfg.ppo.reward_scale});
      file_scale != cfg.ppo.reward_scale) {  // a fork at the warm start's end (CheckCheckpoint)
    const float k = static_cast<float>(cfg.ppo.reward_scale / file_scale);
    nac->ScaleValueOutput(k);
    for (auto& [id, s] : ns) {
      for (float& v : s.value) v *= k;
      for (float& r : s.reward) r *= k;  // bootstraps included: linear in the value
    }
  }
  if (meta.contains("file_init_log_std") && meta["file_init_log_std"].get<double>() != cfg.actor_critic.init_log_std) {
    torch::NoGradGuard ng;
    nac->named_parameters()["log_std"].fill_(cfg.actor_critic.init_log_std);
  }
  ncp->to(device);
  nac->to(device);
  auto ncp_opt = std::make_unique<torch::optim::Adam>(
      ncp->parameters(), torch::optim::AdamOptions(cfg.cp_training.lr).weight_decay(cfg.cp_training.weight_decay));
  auto nac_opt = std::make_unique<torch::optim::Adam>(nac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
  ncp_opt->load(a3);
  nac_opt->load(a4);
  ActorCritic nema{nullptr};
  if (torch::serialize::InputArchive a5; ar.try_read("ac_weight_ema", a5)) {
    nema = ActorCritic(cfg.actor_critic, P, S);
    nema->load(a5);
    nema->to(device);
  }
  ActorCritic navg{nullptr};  // absent, or ppo.eval_weight_ema now 0: the average (re)starts at the next update
  if (torch::serialize::InputArchive a7; cfg.ppo.eval_weight_ema > 0 && ar.try_read(kEvalAverageArchive, a7)) {
    navg = ActorCritic(cfg.actor_critic, P, S);
    navg->load(a7);
    navg->to(device);
  }
  std::unique_ptr<DemoReplay> nreplay;
  if (cfg.variant.demo_replay_capacity > 0) {
    nreplay = std::make_unique<DemoReplay>(cfg.variant.demo_replay_capacity, P, S, A);
    if (torch::serialize::InputArchive a6; ar.try_read("demo_replay", a6)) {
      if (absl::Status rs = nreplay->Load(&a6); !rs.ok()) return absl::DataLossError(absl::StrCat(path, ": ", rs.message()));
    }
  }
  torch::Tensor gen_state;
  ar.read("torch_rng", gen_state);
  std::mt19937_64 nrng;
  std::istringstream rs(meta["rng"].get<std::string>());
  rs >> nrng;
  if (rs.fail()) return absl::DataLossError(absl::StrCat(path, ": bad RNG state"));
  std::mt19937_64 nlrng(cfg.seed ^ 0xD1B54A32D192ED03ull);
  if (meta.contains("learn_rng")) {
    std::istringstream lrs(meta["learn_rng"].get<std::string>());
    lrs >> nlrng;
    if (lrs.fail()) return absl::DataLossError(absl::StrCat(path, ": bad learner RNG state"));
  }
  // Commit.
  cp_learn = ncp; ac = nac; cp_opt = std::move(ncp_opt); ac_opt = std::move(nac_opt);
  ac_weight_ema = nema;
  ac_eval_ema = navg;
  demo_replay = std::move(nreplay);
  SyncActingSide();
  learn_rng = nlrng;
  if (old_format) {
    const torch::Tensor ls = actor->named_parameters()["log_std"].detach().to(torch::kCPU).contiguous();
    for (auto& [id, s] : ns) {
      const size_t opened = s.action.size() / A;
      s.version.assign(opened, meta["iteration"].get<int64_t>());
      s.log_std.clear();
      for (size_t k = 0; k < opened; ++k) s.log_std.insert(s.log_std.end(), ls.data_ptr<float>(), ls.data_ptr<float>() + A);
    }
  }
  ppo_lr = meta["ppo_lr"].get<double>();
  task_reward_sum = meta.value("task_reward_sum", 0.0);  // absent before: the first mean after a resume is partial
  task_reward_rows = meta.value("task_reward_rows", int64_t{0});
  for (auto& g : ac_opt->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(ppo_lr);
  buffers = std::move(nb); maps = std::move(nm); slots = std::move(ns); rng = nrng;
  iteration = meta["iteration"].get<int64_t>();
  env_steps = meta["env_steps"].get<int64_t>();
  model_version = meta["model_version"].get<int64_t>();
  stage = static_cast<Stage>(meta["stage"].get<int>());
  {
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(gen_state);
  }
  return absl::OkStatus();
}

// Networks only (for evaluation on other objects): the checkpoint's
// configuration must equal this trainer's (same exclusions as Deserialize);
// its objects and catalogue hashes may differ. Loads the CP and the
// actor-critic, the stage and the counters, recomputes this trainer's maps;
// buffers, slots, optimisers and RNG states keep their fresh values.
absl::Status Trainer::Impl::DeserializePolicy(const Sections& sec, const std::string& path) {
  if (pending) return absl::FailedPreconditionError(absl::StrCat(path, ": cannot load while an update is in flight"));
  auto checked = CheckCheckpoint(sec, path, {"config", "meta", "torch"}, {"num_envs"});
  if (!checked.ok()) return checked.status();
  nlohmann::json& meta = *checked;
  ContactPredictor ncp(cfg.contact_predictor);
  ActorCritic nac(cfg.actor_critic, P, S);
  torch::serialize::InputArchive ar;
  const std::string& tb = sec.at("torch");
  ar.load_from(tb.data(), tb.size(), device);
  torch::serialize::InputArchive a1, a2;
  ar.read("cp", a1);
  ar.read("ac", a2);
  ncp->load(a1);
  nac->load(a2);
  ncp->to(device);
  nac->to(device);
  cp_learn = ncp; ac = nac;
  SyncActingSide();
  cp_opt = std::make_unique<torch::optim::Adam>(
      cp_learn->parameters(), torch::optim::AdamOptions(cfg.cp_training.lr).weight_decay(cfg.cp_training.weight_decay));
  ac_opt = std::make_unique<torch::optim::Adam>(ac->parameters(), torch::optim::AdamOptions(cfg.ppo.lr));
  slots.clear();
  iteration = meta.value("iteration", int64_t{0});
  env_steps = meta.value("env_steps", int64_t{0});
  stage = static_cast<Stage>(meta.value("stage", 0));
  RefreshMaps();
  model_version = meta.value("model_version", int64_t{0});
  return absl::OkStatus();
}

absl::Status Trainer::Save(const std::string& path) {
  E2_TORCH_GUARD_BEGIN
  impl_->Quiesce();
  auto sec = impl_->Serialize();
  if (!sec.ok()) return sec.status();
  return WriteCheckpointFile(path, *sec);
  E2_TORCH_GUARD_END("Trainer::Save")
}

absl::Status Trainer::Load(const std::string& path) {
  auto sec = ReadCheckpointFile(path);
  if (!sec.ok()) return sec.status();
  E2_TORCH_GUARD_BEGIN
  return impl_->Deserialize(*sec, path);
  E2_TORCH_GUARD_END(absl::StrCat("Trainer::Load ", path))
}

absl::Status Trainer::LoadPolicy(const std::string& path) {
  auto sec = ReadCheckpointFile(path);
  if (!sec.ok()) return sec.status();
  E2_TORCH_GUARD_BEGIN
  return impl_->DeserializePolicy(*sec, path);
  E2_TORCH_GUARD_END(absl::StrCat("Trainer::LoadPolicy ", path))
}

absl::StatusOr<std::string> Trainer::SaveToDirectory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  const std::string path = (std::filesystem::path(dir) / CheckpointFileName(impl_->iteration)).string();
  absl::Status st = Save(path);
  if (!st.ok()) return st;
  st = PruneCheckpoints(dir, impl_->cfg.checkpoint.keep_last);
  if (!st.ok()) return st;
  return path;
}

absl::StatusOr<LoadReport> Trainer::LoadLatest(const std::string& dir) {
  LoadReport rep;
  bool other_run = false;  // an intact file of another configuration or catalogue
  for (const std::string& f : ListCheckpoints(dir)) {
    absl::Status st = Load(f);
    if (st.ok()) {
      rep.path = f;
      return rep;
    }
    other_run |= st.code() == absl::StatusCode::kFailedPrecondition;
    rep.skipped.push_back(absl::StrCat(f, ": ", st.message()));
    std::fprintf(stderr, "e2eaff learner: skipping checkpoint %s: %s\n", f.c_str(), std::string(st.message()).c_str());
  }
  std::string msg = absl::StrCat("no valid checkpoint in ", dir);
  for (const auto& s : rep.skipped) absl::StrAppend(&msg, "; ", s);
  // Starting fresh there would bury that run's state under new files (and
  // prune it): the caller must choose another directory or configuration.
  if (other_run) {
    return absl::FailedPreconditionError(
        absl::StrCat(msg, " (the directory holds a run of another configuration: resume it with that run's "
                          "config.json, or use another --run-dir)"));
  }
  return absl::NotFoundError(msg);
}

}  // namespace e2eaff::learner
