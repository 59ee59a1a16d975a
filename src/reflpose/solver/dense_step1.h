// Dense refinement of step 1's model on the two views' integrated depth maps (opt-in).
//
// Step 1 fits G21 to the matched rows, whose view-2 positions lean toward where view 2's
// normal looks like view 1's (docs/matching.md, "What limits step 1's G21"). The depth maps
// need no matching: each view-2 pixel q with integrated (distorted) depth gives the point
// P2' = (u2, v2, d2), which the model carries to P1' = A P2' + t (A = G21^-T,
// solver/point_transform.h); where P1' lands in view 1 the integrated depth there must equal
// P1'_z and view 1's normal must equal Norm(G21 n2'). These residuals, read through bicubic
// interpolation of view 1's crop maps, join step 1's refit on its inliers (a direct,
// ICP-like registration of the two distorted surfaces); the view-2 pixels are re-selected
// each round (those landing inside view 1's mask, with depth and normal agreeing within the
// gates, so that occluded and non-overlapping parts stay out).
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"
#include "reflpose/solver/options.h"
#include "reflpose/solver/step1.h"

namespace reflpose {

// One view's crop maps and the crop's frame: input pixel = (x0, y0) + crop pixel * scale.
struct DenseStep1View {
  const Image* normals = nullptr;  // crop normals (H x W x 3, unit inside the mask)
  const Image* mask = nullptr;     // crop mask (H x W x 1, object > 0.5)
  const Image* depth = nullptr;    // integrated depth of the crop normals [crop px] (shape/integrate.h)
  double x0 = 0.0, y0 = 0.0, scale = 1.0;
};

// Defaults chosen on the validation scenes (docs/matching.md, "Dense step 1").
struct DenseStep1Options {
  int rounds = 3;                // re-selection + refit rounds
  int stride = 3;                // every stride-th crop pixel of view 2 (both axes)
  int erode_px = 2;              // pixels within this distance of view 1's mask boundary are not read
  double weight = 100.0;         // total weight of the dense rows (the matched inliers' is 1)
  double depth_scale_px = 2.0;   // depth residual unit [input px]
  double normal_weight = 10.0;   // normal residual weight (unit-vector difference)
  double gate_depth_px = 6.0;    // |depth residual - its median| beyond this: row left out [input px]
  double gate_normal_deg = 30.0; // angle between n1 and Norm(G21 n2') beyond this: left out [deg]
  double loss_scale = 0.3;       // soft-L1 scale of the dense residuals [residual units]
  int min_rows = 50;             // fewer selected rows: the round is not run
  int max_iterations = 20;       // Ceres iterations per round's refit
  std::string Check() const;
};

struct DenseStep1Stats {
  int rounds = 0;               // rounds run
  int rows = 0;                 // dense rows of the last round
  double depth_mad_before = 0;  // median |depth residual - median| of the first selection [input px]
  double depth_mad_after = 0;   // the same for the last model on its own selection
};

// Refines *m (step 1's model on corrs, inliers its hard inliers) with the dense terms; false
// (and *m unchanged) when no round could run or a refit failed in the first round.
// *dense_rows (optional): the final model's selection as pixel + 3D rows (input pixels, depths
// in input px): each view-2 pixel with the view-1 position the model carries it to, view 1's
// interpolated normal and depth there.
bool DenseRefineStep1(const Correspondences& corrs, const std::vector<char>& inliers, const DenseStep1View& v1,
                      const DenseStep1View& v2, const Step1Options& step1, const DenseStep1Options& options,
                      Step1Model* m, DenseStep1Stats* stats = nullptr, std::vector<PixelNormalCorr>* dense_rows = nullptr);

}  // namespace reflpose
