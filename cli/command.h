// Subcommand registration for e2eaffctl. Each subcommand family lives in its
// own file (dataset_command.cc, ...) and exposes one Register function that
// adds its CLI11 subcommands to the app and stores the action to run in
// `*action` when that subcommand is parsed. The action returns the process
// exit code: 0 success, 1 runtime failure (bad input data, I/O), 2 usage.
// Messages go to stderr, results to stdout.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace e2eaff::cli {

using Action = std::function<int()>;

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

void RegisterDatasetCommand(CLI::App& app, Action* action);
void RegisterAdminCommands(CLI::App& app, Action* action);  // status, checkpoint
void RegisterEvalCommand(CLI::App& app, Action* action);        // eval
void RegisterExperimentCommand(CLI::App& app, Action* action);  // experiment run|table|figures
void RegisterQueryCommand(CLI::App& app, Action* action);   // query-affordance
void RegisterPlotCommand(CLI::App& app, Action* action);    // plot
void RegisterExportCommand(CLI::App& app, Action* action);  // export-policy
// Adds `render` to the `dataset` subcommand.
void RegisterDatasetRenderCommand(CLI::App& dataset, Action* action);

}  // namespace e2eaff::cli
