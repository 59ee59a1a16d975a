// Small JSON helpers shared by the writers: matrices as nested row lists.
#pragma once

#include <nlohmann/json.hpp>

#include "reflpose/core/types.h"

namespace reflpose {

inline nlohmann::json MatToJson(const Mat3& M) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) j.push_back({M(r, 0), M(r, 1), M(r, 2)});
  return j;
}

inline nlohmann::json VecToJson(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

// Reads a 3x3 matrix stored as rows; throws std::runtime_error naming `what`.
Mat3 JsonToMat(const nlohmann::json& j, const std::string& what);

// Writes JSON to a file (pretty, 17 significant digits); throws on failure.
void WriteJsonFile(const nlohmann::json& j, const std::string& path);

}  // namespace reflpose
