// Subcommand table of the reflpose CLI: each subcommand lives in its own file and
// registers itself here; main() only dispatches.
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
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

// Numeric checks with short messages (CLI11's PositiveNumber / NonNegativeNumber print the
// double range to 300 digits) that also refuse NaN and Inf.
inline CLI::Validator FiniteNumberCheck(bool allow_zero) {
  return CLI::Validator(
      [allow_zero](std::string& s) -> std::string {
        double v = 0.0;
        if (!CLI::detail::lexical_cast(s, v) || !std::isfinite(v) || !(allow_zero ? v >= 0.0 : v > 0.0))
          return std::string("must be a finite number ") + (allow_zero ? ">= 0" : "> 0") + ", got '" + s + "'";
        return std::string();
      },
      allow_zero ? "NONNEGATIVE" : "POSITIVE");
}
inline const CLI::Validator kPositive = FiniteNumberCheck(false);
inline const CLI::Validator kNonNegative = FiniteNumberCheck(true);

// models/<name>/model.pt of the source tree: the committed weights the subcommands default to.
std::string CommittedModel(const std::string& name);

// Refuses to overwrite an existing file unless force is set.
void CheckOutputFile(const std::string& path, bool force);
// Creates an output directory; refuses one that holds files unless force is set.
void PrepareOutputDir(const std::string& dir, bool force);

}  // namespace reflpose::cli
