// A crop's surface seen through a linear map of its 3D points (issue 4, large tilts): the
// integrated depth of a normal map as a triangle mesh (two triangles per 2 x 2 block of mask
// pixels), each point p = (x, y, z) [crop px] moved to A (p - centroid), projected
// orthographically, fitted into the output crop and rasterised with a z-buffer. The warped
// normals are Norm(A^-T n) of the source normals, and every covered pixel keeps the source
// position it shows, so that matches found on the warped map become rows of the source map.
#pragma once

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

#include <vector>

namespace reflpose {

struct WarpedView {
  Image normals;  // out_size x out_size x 3, 0 where nothing is seen
  Image mask;     // out_size x out_size x 1, 1 where a front-facing triangle is seen
  Image source;   // out_size x out_size x 2: the source crop position [px, centres at +0.5]
  int covered = 0;  // pixels of mask
};

// normals, mask, depth: the source crop (H x W x 3 / 1 / 1; depth [px], +z away from the
// camera, as IntegrateNormals). A: the 3 x 3 point map. margin: share of out_size left free on
// each side. Triangles that the map turns to face away from the camera are dropped. Throws
// std::invalid_argument on size mismatches or a singular A.
WarpedView WarpViewLinear(const Image& normals, const Image& mask, const Image& depth, const Mat3& A, int out_size,
                          double margin = 0.05);

// Rotations about axes in the image plane: for each tilt and each of `axes` axis directions
// (evenly spaced over 360 deg, so both signs of the tilt), Rz(a) Rx(tilt) Rz(-a).
std::vector<Mat3> TiltWarpCandidates(const std::vector<double>& tilts_deg, int axes);

}  // namespace reflpose
