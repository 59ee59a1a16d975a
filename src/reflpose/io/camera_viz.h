// cameras.png: both cameras and the object's points in 3D, seen by a virtual perspective
// camera placed off the plane of the two viewing directions (so the angle between the
// views is visible). Orthographic cameras have no centre: each is drawn as its image
// rectangle (facing the object, behind it along the viewing direction) with an arrow along
// its optical axis.
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/types.h"

namespace reflpose {

struct CameraGlyph {
  Mat3 R_world_from_cam = Mat3::Identity();  // columns: camera x, y, z (optical axis) in the world frame
  Vec3 rgb = Vec3(0.2, 0.4, 1.0);            // colour in [0, 1]
  std::string label;
  bool dashed = false;                       // e.g. the ground truth
};

// points / point_rgb in the world frame (camera 1's when called by `reflpose estimate`);
// the cameras are placed at 2 object radii from the points' centroid. Throws
// std::runtime_error when there is no point or the file cannot be written.
void WriteCamerasPng(const std::vector<Vec3>& points, const std::vector<Vec3>& point_rgb,
                     const std::vector<CameraGlyph>& cameras, const std::string& title, const std::string& path,
                     int size = 640);

}  // namespace reflpose
