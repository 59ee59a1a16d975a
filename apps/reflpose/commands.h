// Subcommand table of the reflpose CLI: each subcommand lives in its own file and
// registers itself here; main() only dispatches.
#pragma once

#include <CLI/CLI.hpp>
#include <stdexcept>
#include <string>

namespace reflpose::cli {

// Thrown by subcommands for user-facing failures: main prints "reflpose: <what>" on one
// line and exits with `code`.
struct CommandError : std::runtime_error {
  CommandError(const std::string& what, int code = 1) : std::runtime_error(what), code(code) {}
  int code;
};

void RegisterSolveCommand(CLI::App& app);
void RegisterSynthCommand(CLI::App& app);
void RegisterBenchCommand(CLI::App& app);
void RegisterDemoCommand(CLI::App& app);
void RegisterCompareCommand(CLI::App& app);
void RegisterTrainCommand(CLI::App& app);
void RegisterMatchCommand(CLI::App& app);
void RegisterRenderCommand(CLI::App& app);   // render_command.cc (render module)
void RegisterDatasetCommand(CLI::App& app);  // dataset_command.cc (render module)
void RegisterShapeCommand(CLI::App& app);
void RegisterEstimateCommand(CLI::App& app);

// Refuses to overwrite an existing file unless force is set.
void CheckOutputFile(const std::string& path, bool force);
// Creates an output directory; refuses one that holds files unless force is set.
void PrepareOutputDir(const std::string& dir, bool force);

}  // namespace reflpose::cli
