// reflpose: relative camera pose and shape from the reflections of a shiny object.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>

#include "commands.h"

#ifndef REFLPOSE_VERSION
#define REFLPOSE_VERSION "0.0.0"
#endif
#ifndef REFLPOSE_SOURCE_DIR
#define REFLPOSE_SOURCE_DIR "."
#endif

namespace reflpose::cli {

std::string CommittedModel(const std::string& name) {
  return std::string(REFLPOSE_SOURCE_DIR) + "/models/" + name + "/model.pt";
}

void CheckOutputFile(const std::string& path, bool force) {
  namespace fs = std::filesystem;
  if (fs::exists(path) && !force) {
    throw CommandError(path + " already exists; pass --force to overwrite it");
  }
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent)) {
    throw CommandError("output directory " + parent.string() + " does not exist");
  }
}

void PrepareOutputDir(const std::string& dir, bool force) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) throw CommandError(dir + " exists and is not a directory");
  if (fs::exists(dir, ec) && !fs::is_empty(dir, ec) && !force)
    throw CommandError("output directory " + dir + " is not empty; pass --force to write into it");
  fs::create_directories(dir, ec);
  if (ec) throw CommandError("cannot create output directory " + dir + ": " + ec.message());
}

}  // namespace reflpose::cli

int main(int argc, char** argv) {
  CLI::App app{
      "reflpose - relative camera pose (and shape) of two orthographic views of a shiny,\n"
      "textureless object from pixel, 3D (normal) and reflection correspondences."};
  app.set_version_flag("--version", std::string("reflpose ") + REFLPOSE_VERSION);
  app.require_subcommand(1);
  reflpose::cli::RegisterSolveCommand(app);
  reflpose::cli::RegisterSynthCommand(app);
  reflpose::cli::RegisterBenchCommand(app);
  reflpose::cli::RegisterDemoCommand(app);
  reflpose::cli::RegisterCompareCommand(app);
  reflpose::cli::RegisterTrainCommand(app);
  reflpose::cli::RegisterMatchCommand(app);
  reflpose::cli::RegisterRenderCommand(app);
  reflpose::cli::RegisterDatasetCommand(app);
  reflpose::cli::RegisterShapeCommand(app);
  reflpose::cli::RegisterEstimateCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {  // one line, like every other error
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "reflpose: %s (see --help)\n", e.what());
    return e.get_exit_code();
  } catch (const reflpose::cli::CommandError& e) {
    std::fprintf(stderr, "reflpose: %s\n", e.what());
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reflpose: %s\n", e.what());
    return 1;
  }
  return 0;
}
