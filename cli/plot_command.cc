// `e2eaffctl plot RUN_DIR --png OUT.png`: training curves from the server's
// per-iteration metrics (RUN_DIR/metrics.jsonl, server/metrics_log.h).
//
// One PNG with three stacked line plots against environment steps
// (`env_steps`): success rate per split (`mean_success_train`, and every
// other numeric key that starts with `success_` or `mean_success_` or ends in
// `_success_rate`, e.g. the evaluation's test split), the mean reward per
// transition (`mean_reward`), and the losses (`policy_loss`, `value_loss`,
// `cp_loss`; iterations without a CP update, cp_loss = 0, are left out). Lines that are not JSON objects (a partial last
// line after a crash) are skipped and counted. Exit 1 when the file is missing
// or has no usable row, 2 for usage errors.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/command.h"
#include "viz/plot.h"
#include "viz/png.h"

namespace e2eaff::cli {
namespace {

namespace fs = std::filesystem;

struct PlotOptions {
  std::string run_dir;
  std::string png;
  int width = 900;
  int panel_height = 360;
};

int Fail(int code, const std::string& what) {
  std::cerr << "e2eaffctl plot: error: " << what << "\n";
  return code;
}

bool IsSuccessKey(const std::string& k) {
  return absl::StartsWith(k, "success_") || absl::StartsWith(k, "mean_success_") ||
         absl::EndsWith(k, "_success_rate");
}

int RunPlot(const PlotOptions& o) {
  if (o.png.empty()) return Fail(kExitUsage, "--png OUT.png is required");
  const fs::path metrics = fs::path(o.run_dir) / "metrics.jsonl";
  std::ifstream in(metrics);
  if (!in) return Fail(kExitFailure, absl::StrCat("cannot read ", metrics.string(), " (is RUN_DIR a server run directory?)"));
  std::map<std::string, viz::LineSeries> success, reward, losses;
  int rows = 0, skipped = 0;
  std::string line;
  int64_t last_steps = 0, last_iteration = 0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("env_steps") || !j["env_steps"].is_number()) {
      ++skipped;
      continue;
    }
    ++rows;
    const double x = j["env_steps"].get<double>();
    last_steps = j["env_steps"].get<int64_t>();
    last_iteration = j.value("iteration", int64_t{0});
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!it->is_number()) continue;
      const std::string& k = it.key();
      std::map<std::string, viz::LineSeries>* target = nullptr;
      if (IsSuccessKey(k)) target = &success;
      else if (k == "mean_reward") target = &reward;
      else if (k == "policy_loss" || k == "value_loss" || k == "cp_loss") target = &losses;
      if (target == nullptr) continue;
      const double y = it->get<double>();
      // A CP loss of 0 means "no CP update this iteration": no point there
      // (the line joins the iterations that trained the CP).
      if (k == "cp_loss" && y == 0.0) continue;
      viz::LineSeries& s = (*target)[k];
      s.name = k;
      s.x.push_back(x);
      s.y.push_back(y);
    }
  }
  if (rows == 0) {
    return Fail(kExitFailure, absl::StrCat(metrics.string(), " has no metrics rows (", skipped, " unreadable lines)"));
  }
  struct Panel {
    std::string title, y_label;
    std::map<std::string, viz::LineSeries>* series;
    bool unit_range;
  };
  std::vector<Panel> panels = {{"SUCCESS RATE PER SPLIT", "success", &success, true},
                               {"MEAN REWARD PER STEP", "reward", &reward, false},
                               {"LOSSES", "loss", &losses, false}};
  std::vector<viz::Image> images;
  for (const Panel& p : panels) {
    std::vector<viz::LineSeries> series;
    for (auto& [k, s] : *p.series) {
      if (std::any_of(s.y.begin(), s.y.end(), [](double v) { return std::isfinite(v); })) series.push_back(s);
    }
    if (series.empty()) continue;
    viz::LinePlotOptions po;
    po.width = o.width;
    po.height = o.panel_height;
    po.title = p.title;
    po.x_label = "ENVIRONMENT STEPS";
    po.y_label = p.y_label;
    if (p.unit_range) {
      po.y_min = 0.0;
      po.y_max = 1.0;
    }
    auto img = viz::RenderLinePlot(series, po);
    if (!img.ok()) return Fail(kExitFailure, absl::StrCat(p.title, ": ", img.status().message()));
    images.push_back(std::move(*img));
  }
  if (images.empty()) return Fail(kExitFailure, absl::StrCat(metrics.string(), " has no success, reward or loss values"));
  int h = 0;
  for (const auto& im : images) h += im.height();
  viz::Image out(o.width, h, viz::kWhite);
  int y0 = 0;
  for (const auto& im : images) {
    for (int y = 0; y < im.height(); ++y)
      for (int x = 0; x < im.width(); ++x) out.Set(x, y0 + y, im.at(x, y));
    y0 += im.height();
  }
  if (auto st = viz::WritePng(o.png, out); !st.ok()) return Fail(kExitFailure, std::string(st.message()));
  std::cout << absl::StrFormat("wrote %s: %d iterations (last: iteration %d, %d env steps), %d plots", o.png, rows,
                               last_iteration, last_steps, images.size());
  if (skipped > 0) std::cout << absl::StrFormat(", %d unreadable lines skipped", skipped);
  std::cout << "\n";
  return kExitOk;
}

}  // namespace

void RegisterPlotCommand(CLI::App& app, Action* action) {
  auto o = std::make_shared<PlotOptions>();
  CLI::App* p = app.add_subcommand("plot", "Plot success, reward and losses against env steps from RUN_DIR/metrics.jsonl");
  p->add_option("RUN_DIR", o->run_dir, "server run directory (holds metrics.jsonl)")->required();
  p->add_option("--png", o->png, "output PNG path")->required();
  p->add_option("--width", o->width, "image width in pixels")->check(CLI::Range(300, 4000))->capture_default_str();
  p->add_option("--panel-height", o->panel_height, "height of each plot")->check(CLI::Range(200, 4000))->capture_default_str();
  p->callback([o, action] { *action = [o] { return RunPlot(*o); }; });
}

}  // namespace e2eaff::cli
