// throwaway: RM score (G = I) along the true rotation axis' Euler (phi, theta) over eta, per dev pair
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include "reflpose/core/rotation.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/estimate.h"
#include "reflpose/pipeline/single_view.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/rmap/estimate.h"
#include "reflpose/core/rm_layout.h"
using namespace reflpose;
int main(int argc, char** argv) {
  const std::string dir = argv[1];
  const int n = std::atoi(argv[2]);
  EstimateOptions o;
  SingleViewOptions sv = o.single_view; sv.integrate = false; sv.threads = 2;
  for (int i = 0; i < n; ++i) {
    char name[16]; std::snprintf(name, sizeof name, std::getenv("W6") ? "%06d" : "%03d", i);
    const std::string p = dir + "/" + name;
    Image im1 = ReadImageLinear(p + "/view1.exr"), im2 = ReadImageLinear(p + "/view2.exr");
    Image m1 = ReadMask(p + "/mask1.png"), m2 = ReadMask(p + "/mask2.png");
    nlohmann::json g; std::ifstream(p + "/gt.json") >> g;
    Mat3 gt; for (int r = 0; r < 3; ++r) for (int c = 0; c < 3; ++c) gt(r, c) = g["R21"][r][c];
    const SingleViewResult v1 = EstimateSingleView(im1, m1, sv), v2 = EstimateSingleView(im2, m2, sv);
    const bool gtn = argc > 3;
    const RmGrid rm1 = gtn ? EstimateRm(ReadExr(p + "/normal1.exr"), im1, m1, o.matcher.rm) : EstimateRm(v1.normals, v1.input.image, v1.input.mask, o.matcher.rm);
    const RmGrid rm2 = gtn ? EstimateRm(ReadExr(p + "/normal2.exr"), im2, m2, o.matcher.rm) : EstimateRm(v2.normals, v2.input.image, v2.input.mask, o.matcher.rm);
    const EulerZXZ e = RotationToEulerZXZ(gt, false);
    auto limit = [](RmGrid rm, double max_deg) {
      const int s = rm.size();
      for (int i = 0; i < s; ++i) for (int j = 0; j < s; ++j) {
        if (!rm.InDisk(i, j)) continue;
        const Vec3 nn = NormalOfDisk(DiskOfPixel(i, j, s), RmLayout::kReflection);
        if (RadToDeg(std::acos(std::min(1.0, std::abs(nn.z())))) > max_deg) rm.confidence.at(j, i) = 0.0f;
      }
      return rm;
    };
    std::printf("%s true %5.1f best:", name, RadToDeg(e.eta));
    for (int var = 0; var < 6; ++var) {
      const double al[6] = {0.0, 0.25, 0.5, 0.75, 1.0, 1.5};
      RmAlignOptions ao = o.matcher.rm_align;
      double best = -9, be = 0;
      for (double eta = 0; eta <= 90.01; eta += 2.5) {
        const Mat3 R = EulerZXZToRotation<double>(e.phi, DegToRad(eta), e.theta);
        double sc = RmAlignmentScore(rm1, rm2, Gbr{}, R, Gbr{}, ao);
        if (sc <= -1.0) continue;
        if (al[var] > 0) {
          const double s11 = RmAlignmentScore(rm1, rm1, Gbr{}, R, Gbr{}, ao), s22 = RmAlignmentScore(rm2, rm2, Gbr{}, R.transpose(), Gbr{}, ao);
          sc -= al[var] * 0.5 * (s11 + s22);
        }
        if (sc > best) { best = sc; be = eta; }
      }
      std::printf(" %5.1f", be);
    }
    std::printf("\n");
    std::fflush(stdout);
  }
}
