// `reflpose compare --pose pose.json --gt gt.json`: rotation error of an estimate against
// ground truth (any JSON with an "R21" 3x3 row list: pose files, gt.json of pairs/synth).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "reflpose/core/rotation.h"
#include "reflpose/io/json_util.h"

namespace reflpose::cli {
namespace {

Mat3 ReadR21(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw CommandError(path + ": is a directory, not a JSON file");
  std::ifstream in(path);
  if (!in) throw CommandError(path + ": cannot open the file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw CommandError(path + ": malformed JSON");
  }
  if (!j.is_object() || !j.contains("R21") || j["R21"].is_null()) {
    throw CommandError(path + ": no \"R21\" (was eta resolved?)");
  }
  try {
    const Mat3 R = JsonToMat(j["R21"], "R21");
    if (!IsRotation(R, 1e-4)) throw CommandError(path + ": \"R21\" is not a rotation matrix");
    return R;
  } catch (const std::runtime_error& e) {
    throw CommandError(path + ": " + e.what());
  }
}

}  // namespace

void RegisterCompareCommand(CLI::App& app) {
  auto pose = std::make_shared<std::string>(), gt = std::make_shared<std::string>();
  CLI::App* sub = app.add_subcommand("compare", "Print the geodesic rotation error [deg] of R21 in --pose against --gt");
  sub->add_option("--pose", *pose, "estimate (pose.json)")->required();
  sub->add_option("--gt", *gt, "ground truth (gt.json)")->required();
  sub->callback([pose, gt]() {
    std::printf("%.9g\n", RotationErrorDeg(ReadR21(*pose), ReadR21(*gt)));
  });
}

}  // namespace reflpose::cli
