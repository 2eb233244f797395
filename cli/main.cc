// e2eaffctl: the command-line client of e2eaff (DESIGN.md "Processes").
// Subcommands are registered from their own files (cli/command.h).
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "cli/command.h"
#include "e2eaff/version.h"
#include "platform/mutex_checks.h"
#include "platform/openblas_core.h"

int main(int argc, char** argv) {
  // First: it may re-execute the program so OpenBLAS loads with a kernel
  // family this CPU runs; the servers and workers it starts inherit the
  // choice (platform/openblas_core.h).
  e2eaff::platform::EnsureOpenblasCoretype(argv);
  e2eaff::platform::ConfigureAbslDeadlockDetection();  // platform/mutex_checks.h
  CLI::App app{"e2eaffctl: command-line client of the e2eaff affordance service"};
  app.set_version_flag("--version", std::string("e2eaffctl ") + E2EAFF_VERSION + "\n" +
                                        e2eaff::platform::OpenblasCoreReport());
  app.require_subcommand(1);
  e2eaff::cli::Action action;
  e2eaff::cli::RegisterDatasetCommand(app, &action);
  e2eaff::cli::RegisterAdminCommands(app, &action);
  e2eaff::cli::RegisterEvalCommand(app, &action);
  e2eaff::cli::RegisterExperimentCommand(app, &action);
  e2eaff::cli::RegisterQueryCommand(app, &action);
  e2eaff::cli::RegisterPlotCommand(app, &action);
  e2eaff::cli::RegisterExportCommand(app, &action);
  e2eaff::cli::RegisterDatasetRenderCommand(*app.get_subcommand("dataset"), &action);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? e2eaff::cli::kExitOk : e2eaff::cli::kExitUsage;
  }
  if (!action) {
    std::cerr << app.help();
    return e2eaff::cli::kExitUsage;
  }
  return action();
}
