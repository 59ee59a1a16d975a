// Photometric eta search (pipeline/rm_align.h) and RM SIFT matching on analytic mirror
// spheres: two views related by R21, each normal map distorted by its own GBR.
#include "reflpose/pipeline/rm_align.h"

#include <gtest/gtest.h>

#include "reflpose/testing/mirror_sphere.h"

#include <cmath>
#include <cstdio>
#include <random>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/match/rm_sift.h"
#include "reflpose/pipeline/distortion.h"
#include "reflpose/rmap/estimate.h"
#include "reflpose/solver/combined_transform.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/synthetic.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {
namespace {

// A textured environment (world = camera-1 frame): smooth trend plus blobs.
double Env(const Vec3& l) {
  double v = 1.0 + 0.5 * l.x() - 0.3 * l.z();
  const Vec3 c[4] = {Vec3(0.6, 0.3, -0.74).normalized(), Vec3(-0.5, 0.5, -0.7).normalized(),
                     Vec3(0.1, -0.8, -0.6).normalized(), Vec3(0.7, -0.2, 0.68).normalized()};
  for (int k = 0; k < 4; ++k) v += (2.0 + k) * std::exp(-(l - c[k]).squaredNorm() / 0.02);
  v += 0.4 * std::sin(9.0 * l.x()) * std::cos(7.0 * l.y());
  return v;
}

RmGrid SphereRm(const Mat3& R_view_from_world, const Gbr& g) {
  testing::SphereView v = testing::MirrorSphereView(128, 0.48, R_view_from_world, Env, 0.2);
  Image& n = v.normals;
  const Image &m = v.mask, &img = v.image;
  std::mt19937_64 rng(1);
  DistortNormalImage(&n, m, g, 0.0, 0.0, rng);
  return EstimateRm(n, img, m, RmEstimateOptions{});
}

// Two mirror-sphere views 30 deg apart, each with its own GBR, and step 1's exact model.
class RmAlignSpheres : public ::testing::Test {
 protected:
  void SetUp() override {
    m.G21 = GbrInverseTranspose(g1) * R21 * GbrMatrix(g2).transpose();
    ASSERT_TRUE(NormalizeG21(&m.G21, &m.angles));
  }
  const Mat3 R21 = RotationFromAxisAngle(Vec3(0.4, -0.7, 0.3).normalized() * DegToRad(30.0));
  const Gbr g1{0.2, -0.1, 1.2}, g2{-0.15, 0.25, 0.85};
  const RmGrid rm1 = SphereRm(Mat3::Identity(), g1), rm2 = SphereRm(R21.transpose(), g2);
  Step1Model m;
};

TEST_F(RmAlignSpheres, RecoversEtaFromTheRmsAgreement) {
  const RmAlignResult a = AlignRmsOverEta(m, rm1, rm2);
  ASSERT_TRUE(a.ok);
  const auto d = DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta);
  ASSERT_TRUE(d.has_value());
  EXPECT_LT(RotationErrorDeg(d->R21, R21), 0.5);
  EXPECT_GT(a.correlation, 0.95);
  EXPECT_LT(a.second_best, a.correlation - 0.05);  // a clear peak
  ASSERT_GT(a.corrs.size(), 100u);
  for (const ReflectionCorr& c : a.corrs) {  // the rows agree with the true geometry
    const Vec3 l2_true = R21.transpose() * Reflect<double>(GbrUndistort(c.n1, g1));
    EXPECT_LT(RadToDeg(AngleBetween(l2_true, Reflect<double>(GbrUndistort(c.n2, g2)))), 1.0);
  }
}

// The symmetric score (view 1's texels in view 2's map and view 2's in view 1's, averaged)
// finds the same eta, with a clear peak, in both orders of the views.
TEST_F(RmAlignSpheres, SymmetricScoreRecoversEta) {
  RmAlignOptions o;
  o.symmetric = true;
  const RmAlignResult a = AlignRmsOverEta(m, rm1, rm2, o);
  const auto answer = a.ok ? DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta) : std::nullopt;
  EXPECT_LT(answer ? RotationErrorDeg(answer->R21, R21) : 180.0, 0.5);
  EXPECT_GT(a.correlation, 0.95);
  EXPECT_LT(a.second_best, a.correlation - 0.05);
  // At the true transfer the forward and the reverse scores agree on clean maps.
  const double forward = RmAlignmentScore(rm1, rm2, g1, R21, g2, RmAlignOptions{});
  const double reverse = RmAlignmentScore(rm2, rm1, g2, R21.transpose(), g1, RmAlignOptions{});
  EXPECT_NEAR(forward, reverse, 0.02);
}

// The family's volume factor multiplies the score by (sin^2 eta)^(f e) and nothing else; on clean
// maps the sweep still finds the true eta with it on.
TEST_F(RmAlignSpheres, FamilyMeasureScalesTheScoreBySinSquaredEta) {
  RmAlignOptions on;
  on.family_measure = 1.0;
  const double plain = RmAlignmentScore(rm1, rm2, g1, R21, g2, RmAlignOptions{});
  const double with = RmAlignmentScore(rm1, rm2, g1, R21, g2, on);
  const double s2 = 1.0 - R21(2, 2) * R21(2, 2);
  ASSERT_GT(plain, 0.5);
  EXPECT_NEAR(with / plain, std::pow(s2, on.sreg_exponent), 1e-12);
  EXPECT_LT(with, plain);  // sin^2 < 1 at 30 deg
  const RmAlignResult a = AlignRmsOverEta(m, rm1, rm2, on);
  const auto d = a.ok ? DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta) : std::nullopt;
  EXPECT_LT(d ? RotationErrorDeg(d->R21, R21) : 180.0, 0.5);
}

TEST_F(RmAlignSpheres, EveryScoreRecoversEtaAndConcordanceRejectsAFlatMap) {
  for (RmAlignScore score : {RmAlignScore::kAbsDifference, RmAlignScore::kCorrelation, RmAlignScore::kConcordance}) {
    RmAlignOptions o;
    o.score = score;
    const RmAlignResult a = AlignRmsOverEta(m, rm1, rm2, o);
    ASSERT_TRUE(a.ok) << static_cast<int>(score);
    const auto d = DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta);
    ASSERT_TRUE(d.has_value());
    EXPECT_LT(RotationErrorDeg(d->R21, R21), 0.5) << static_cast<int>(score);
    EXPECT_LT(a.second_best, a.correlation - 0.05) << static_cast<int>(score);
  }
  // A view-2 map of constant colour (rm2's mean where confident): 1 - RMS difference still
  // rewards it (the log values are close to their mean), the concordance does not.
  RmGrid flat = rm2;
  double sum[3] = {0, 0, 0};
  int n = 0;
  for (int i = 0; i < flat.size(); ++i) {
    for (int j = 0; j < flat.size(); ++j) {
      if (!flat.InDisk(i, j) || flat.confidence.at(j, i) < 0.3f) continue;
      for (int ch = 0; ch < 3; ++ch) sum[ch] += flat.rgb.at(j, i, ch);
      ++n;
    }
  }
  ASSERT_GT(n, 100);
  for (int i = 0; i < flat.size(); ++i) {
    for (int j = 0; j < flat.size(); ++j) {
      for (int ch = 0; ch < 3; ++ch) flat.rgb.at(j, i, ch) = flat.InDisk(i, j) ? static_cast<float>(sum[ch] / n) : 0.0f;
    }
  }
  RmAlignOptions ccc, abs;
  ccc.score = RmAlignScore::kConcordance;
  abs.score = RmAlignScore::kAbsDifference;
  const double ccc_true = RmAlignmentScore(rm1, rm2, g1, R21, g2, ccc);
  const double ccc_flat = RmAlignmentScore(rm1, flat, g1, R21, g2, ccc);
  const double abs_flat = RmAlignmentScore(rm1, flat, g1, R21, g2, abs);
  EXPECT_GT(ccc_true, 0.9);
  EXPECT_LT(ccc_flat, 0.25);  // only the channels' different means covary (the score pools RGB)
  EXPECT_GT(abs_flat, ccc_flat + 0.3) << "absdiff " << abs_flat << ", concordance " << ccc_flat;
}

// A rim brightening fixed to the camera (E x (1 + 4 (1 - c)^2), c = -n_z of the texel's
// undistorted normal) on both maps: the radial gain term removes it from the absdiff score.
TEST_F(RmAlignSpheres, RadialGainRemovesARimBrighteningFixedToTheCamera) {
  auto rim = [](const RmGrid& rm, const Gbr& g) {
    RmGrid out = rm;
    for (int i = 0; i < out.size(); ++i) {
      for (int j = 0; j < out.size(); ++j) {
        if (!out.InDisk(i, j)) continue;
        const Vec3 n = GbrUndistort(NormalOfDisk(DiskOfPixel(i, j, out.size()), RmLayout::kReflection), g);
        const double a = 1.0 - std::clamp(-n.z(), 0.0, 1.0);
        for (int ch = 0; ch < 3; ++ch) out.rgb.at(j, i, ch) *= static_cast<float>(1.0 + 4.0 * a * a);
      }
    }
    return out;
  };
  const RmGrid r1 = rim(rm1, g1), r2 = rim(rm2, g2);
  RmAlignOptions plain, radial;
  radial.radial_gain = true;
  const double clean = RmAlignmentScore(rm1, rm2, g1, R21, g2, plain);
  const double with_rim = RmAlignmentScore(r1, r2, g1, R21, g2, plain);
  const double removed = RmAlignmentScore(r1, r2, g1, R21, g2, radial);
  // The rim costs the plain score at the true transfer; the fitted gain gives most of it back.
  EXPECT_LT(with_rim, clean - 0.01) << clean << " " << with_rim;
  EXPECT_GT(removed, with_rim + 0.5 * (clean - with_rim)) << clean << " " << with_rim << " " << removed;
  for (const RmAlignOptions& o : {plain, radial}) {
    const RmAlignResult a = AlignRmsOverEta(m, r1, r2, o);
    ASSERT_TRUE(a.ok);
    const auto d = DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta);
    ASSERT_TRUE(d.has_value());
    std::printf("radial gain %d: rotation error %.3f deg\n", o.radial_gain ? 1 : 0, RotationErrorDeg(d->R21, R21));
    if (o.radial_gain) {
      EXPECT_LT(RotationErrorDeg(d->R21, R21), 0.5);
    }
  }
}

// A few texels of view 1's map far too bright (a sharp light's interpolation error, a hot
// pixel): without the cap they dominate the RMS even at the true transfer; with diff_cap their
// squared difference counts at most cap^2 and the score at the truth stays near the clean one.
TEST_F(RmAlignSpheres, DiffCapKeepsAFewHotTexelsFromDecidingTheScore) {
  RmGrid hot = rm1;
  int k = 0, changed = 0;
  for (int i = 0; i < hot.size(); ++i) {
    for (int j = 0; j < hot.size(); ++j) {
      if (!hot.InDisk(i, j) || hot.confidence.at(j, i) < 0.3f || (k++ % 40) != 0) continue;
      for (int ch = 0; ch < 3; ++ch) hot.rgb.at(j, i, ch) *= 1000.0f;
      ++changed;
    }
  }
  ASSERT_GT(changed, 50);
  // Without and with the mirror / normal mix (its weight is fitted without the cap, the
  // differences from the mixed value are capped).
  for (const bool mix : {false, true}) {
    RmAlignOptions plain, capped;
    plain.diff_cap = 0.0;  // (the default caps at 3)
    capped.diff_cap = 0.5;
    plain.normal_transfer_mix = capped.normal_transfer_mix = mix;
    const double clean_plain = RmAlignmentScore(rm1, rm2, g1, R21, g2, plain);
    const double clean_capped = RmAlignmentScore(rm1, rm2, g1, R21, g2, capped);
    const double hot_plain = RmAlignmentScore(hot, rm2, g1, R21, g2, plain);
    const double hot_capped = RmAlignmentScore(hot, rm2, g1, R21, g2, capped);
    std::printf("%s: score at the truth: clean %.3f / %.3f, hot texels %.3f / %.3f (plain / capped)\n",
                mix ? "with the mix" : "without the mix", clean_plain, clean_capped, hot_plain, hot_capped);
    // On clean maps the cap changes almost nothing (the differences are small)...
    EXPECT_NEAR(clean_capped, clean_plain, 0.01);
    // ...the hot texels (1 in 40, log difference ~ 6.9) cost the plain score most of its value,
    // the capped one at most sqrt(1/40) x 0.5 = 0.08.
    EXPECT_LT(hot_plain, clean_plain - 0.5);
    EXPECT_GT(hot_capped, clean_capped - 0.09);
    const RmAlignResult a = AlignRmsOverEta(m, hot, rm2, capped);
    ASSERT_TRUE(a.ok);
    const auto d = DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta);
    ASSERT_TRUE(d.has_value());
    EXPECT_LT(RotationErrorDeg(d->R21, R21), 0.5);
  }
}

// The mirror / normal mix (normal_transfer_mix, and through its weight auto_mix_weight): on
// mirror spheres its fitted weight stays small and eta is found; a strong diffuse base that
// follows the world normal (added to both maps) raises the weight, which is what the matcher's
// material-aware choice keys on.
// rm plus a diffuse base: a smooth function of the world normal (gain x (30, 39, 48) at its mean).
RmGrid WithDiffuseBase(const RmGrid& rm, const Gbr& g, const Mat3& R_world_from_view, double gain = 1.0) {
  RmGrid out = rm;
  for (int i = 0; i < out.size(); ++i) {
    for (int j = 0; j < out.size(); ++j) {
      if (!out.InDisk(i, j) || out.confidence.at(j, i) <= 0.0f) continue;
      const Vec3 w = R_world_from_view * GbrUndistort(NormalOfDisk(DiskOfPixel(i, j, out.size()), RmLayout::kReflection), g);
      const double d = gain * 30.0 * (1.0 + 0.8 * w.x() - 0.6 * w.y() + 0.5 * w.x() * w.z());
      for (int ch = 0; ch < 3; ++ch) out.rgb.at(j, i, ch) += static_cast<float>(d * (1.0 + 0.3 * ch));
    }
  }
  return out;
}

TEST_F(RmAlignSpheres, MixWeightIsSmallForAMirrorAndLargeForADiffuseBase) {
  auto diffuse = [](const RmGrid& rm, const Gbr& g, const Mat3& R_world_from_view) {
    return WithDiffuseBase(rm, g, R_world_from_view);
  };
  RmAlignOptions mix;
  mix.normal_transfer_mix = true;
  mix.diffuse_base = 0.0;  // the mix alone (the default base removal would take the lobe out first)
  const RmAlignResult mirror = AlignRmsOverEta(m, rm1, rm2, mix);
  ASSERT_TRUE(mirror.ok);
  const auto d = DecomposeG21(m.G21, m.angles.phi, mirror.eta, m.angles.theta);
  ASSERT_TRUE(d.has_value());
  EXPECT_LT(RotationErrorDeg(d->R21, R21), 1.0);
  EXPECT_GE(mirror.mix_weight, 0.0);
  const RmAlignResult base = AlignRmsOverEta(m, diffuse(rm1, g1, Mat3::Identity()), diffuse(rm2, g2, R21), mix);
  ASSERT_TRUE(base.ok);
  std::printf("mix weight: mirror %.3f, with a diffuse base %.3f\n", mirror.mix_weight, base.mix_weight);
  EXPECT_LT(mirror.mix_weight, 0.3);
  EXPECT_GT(base.mix_weight, 0.5);
  // Without the mix no weight is reported.
  EXPECT_EQ(AlignRmsOverEta(m, rm1, rm2).mix_weight, -1.0);
}

TEST_F(RmAlignSpheres, DiffuseBaseIsRemovedFromADiffuseLobeAndLeftOnAMirror) {
  RmAlignOptions off;
  off.diffuse_base = 0.0;
  const RmAlignOptions on;  // the default: the base removed where it holds >= 65% of the energy
  ASSERT_GT(on.diffuse_base, 0.0);
  auto eta_error = [&](const RmAlignResult& a) {
    if (!a.ok) return 180.0;
    const auto d = DecomposeG21(m.G21, m.angles.phi, a.eta, m.angles.theta);
    return d ? RotationErrorDeg(d->R21, R21) : 180.0;
  };
  // A mirror: its two RMs disagree under the normal transfer, the base is small, the maps are
  // scored as they are.
  const RmAlignResult mirror_on = AlignRmsOverEta(m, rm1, rm2, on), mirror_off = AlignRmsOverEta(m, rm1, rm2, off);
  ASSERT_TRUE(mirror_on.ok);
  EXPECT_LT(mirror_on.base_share, on.diffuse_base_min_share);
  EXPECT_EQ(mirror_off.base_share, -1.0);
  EXPECT_EQ(mirror_on.eta, mirror_off.eta);
  EXPECT_EQ(mirror_on.correlation, mirror_off.correlation);
  // The same mirror under a strong diffuse lobe (a function of the world normal, moved by the
  // normal transfer): the base holds most of the energy and is taken out.
  const RmGrid d1 = WithDiffuseBase(rm1, g1, Mat3::Identity(), 3.0), d2 = WithDiffuseBase(rm2, g2, R21, 3.0);
  const RmAlignResult lobe_on = AlignRmsOverEta(m, d1, d2, on), lobe_off = AlignRmsOverEta(m, d1, d2, off);
  std::printf("base share: mirror %.3f, with a diffuse lobe %.3f; rotation error with the lobe: base removed %.2f deg, "
              "kept %.2f deg (mirror alone %.2f)\n",
              mirror_on.base_share, lobe_on.base_share, eta_error(lobe_on), eta_error(lobe_off), eta_error(mirror_off));
  EXPECT_GT(lobe_on.base_share, on.diffuse_base_min_share);
  EXPECT_LT(eta_error(lobe_on), 1.0);
  EXPECT_LT(eta_error(lobe_on), eta_error(lobe_off));
  // What is left after the removal is close to the mirror alone: within a small part of the lobe.
  RmGrid out1, out2;
  RemoveDiffuseBase(d1, d2, m.G21, on, &out1, &out2);
  double diff = 0.0, lobe = 0.0;
  int n = 0;
  for (int i = 0; i < rm1.size(); ++i) {
    for (int j = 0; j < rm1.size(); ++j) {
      if (!rm1.InDisk(i, j) || rm1.confidence.at(j, i) < on.min_confidence) continue;
      diff += std::abs(out1.rgb.at(j, i, 0) - rm1.rgb.at(j, i, 0));
      lobe += d1.rgb.at(j, i, 0) - rm1.rgb.at(j, i, 0);
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  std::printf("mean |removed - mirror| %.3f against a mean lobe of %.3f\n", diff / n, lobe / n);
  EXPECT_LT(diff, 0.1 * lobe);
  // Bad inputs.
  EXPECT_THROW(RemoveDiffuseBase(d1, ConvertLayout(d2, RmLayout::kNormal, d2.size()), m.G21, on, &out1, &out2),
               std::invalid_argument);
  EXPECT_THROW(RemoveDiffuseBase(d1, ConvertLayout(d2, RmLayout::kReflection, 64), m.G21, on, &out1, &out2),
               std::invalid_argument);
  EXPECT_THROW(RemoveDiffuseBase(d1, d2, Mat3::Zero(), on, &out1, &out2), std::invalid_argument);
}

TEST(RmAlign, RefinementRepairsAWrongStepOneModel) {
  // Pixel + 3D rows of a synthetic pair (noise, 30% outliers) and the mirror-sphere RMs of
  // the same rotation and GBRs; step 1's (phi, theta) are 12 and 10 deg off, as on renders.
  SyntheticOptions so;
  so.num_pixel_normal = 800;
  so.num_reflection = 0;
  so.pixel_noise_px = 1.0;
  so.normal_noise_deg = 3.0;
  so.pixel_outlier_ratio = 0.3;
  so.eta_min_deg = 20.0;
  so.eta_max_deg = 40.0;
  const SyntheticSet set = GenerateSynthetic(so, 7);
  const RmGrid rm1 = SphereRm(Mat3::Identity(), set.g1), rm2 = SphereRm(set.R21.transpose(), set.g2);
  // Mirrors, scored as they are: this environment is bright everywhere (no dark part, unlike the
  // HDRIs), so the two views' minimum under the normal transfer stays high and the diffuse-base
  // test (RmAlignOptions::diffuse_base_min_share) would take these mirror RMs for a diffuse pair.
  RmAlignOptions mirror_options;
  mirror_options.diffuse_base = 0.0;
  const EulerZXZ e = set.euler;
  const Mat3 R_wrong = EulerZXZToRotation<double>(e.phi + DegToRad(12.0), e.eta, e.theta - DegToRad(10.0));
  Step1Model m;
  m.G21 = CombinedTransform(R_wrong, set.g1, set.g2);
  ASSERT_TRUE(NormalizeG21(&m.G21, &m.angles));
  const RmAlignResult sweep = AlignRmsOverEta(m, rm1, rm2, mirror_options);
  double sweep_error = 180.0;
  if (sweep.ok) {
    const auto d = DecomposeG21(m.G21, m.angles.phi, sweep.eta, m.angles.theta);
    if (d) sweep_error = RotationErrorDeg(d->R21, set.R21);
  }
  EXPECT_GT(sweep_error, 5.0);  // the sweep alone cannot repair (phi, theta)
  Correspondences rows = set.corrs;
  for (auto& c : rows.pixel_normal) { c.n1.normalize(); c.n2.normalize(); }
  RmRefineInput in;
  in.rows = &rows;
  RmAlignOptions o = mirror_options;
  Step1Model refined;
  const RmAlignResult r = RefineRmAlignment(m, sweep, rm1, rm2, in, o, &refined);
  ASSERT_TRUE(r.ok);
  ASSERT_TRUE(r.refined);
  RmAlignOptions weak_prior = mirror_options;
  weak_prior.sreg_exponent = o.refine_sreg_exponent;
  EXPECT_GT(RmAlignmentScore(rm1, rm2, set.g1, set.R21, set.g2, weak_prior), 0.9);  // the truth agrees
  EXPECT_LT(RmAlignmentScore(rm1, rm2, set.g1, R_wrong, set.g2, weak_prior), 0.9);  // a wrong rotation less
  EXPECT_LT(RotationErrorDeg(r.R21, set.R21), 2.0)
      << "sweep error " << sweep_error << " deg; RM score refined " << RmAlignmentScore(rm1, rm2, r.g1, r.R21, r.g2, weak_prior)
      << ", true " << RmAlignmentScore(rm1, rm2, set.g1, set.R21, set.g2, weak_prior);
  ASSERT_GT(r.corrs.size(), 100u);
  int good = 0;
  for (const ReflectionCorr& c : r.corrs) {
    const Vec3 l2_true = set.R21.transpose() * Reflect<double>(GbrUndistort(c.n1, set.g1));
    good += RadToDeg(AngleBetween(l2_true, Reflect<double>(GbrUndistort(c.n2, set.g2)))) < 5.0;
  }
  EXPECT_GT(good, 0.8 * r.corrs.size()) << good << " of " << r.corrs.size();
  // The refined step-1 model's angles follow the refined rotation.
  Step1Model truth;
  truth.G21 = CombinedTransform(set.R21, set.g1, set.g2);
  ASSERT_TRUE(NormalizeG21(&truth.G21, &truth.angles));
  EXPECT_LT((refined.G21 - truth.G21).norm() / truth.G21.norm(), 0.1);
  // Deterministic.
  Step1Model again;
  const RmAlignResult r2 = RefineRmAlignment(m, sweep, rm1, rm2, in, o, &again);
  EXPECT_TRUE(r2.R21 == r.R21);
  // The canonical-GBR prior: without centres it does nothing, whatever its weight; centred on
  // GBRs far from the truth and made strong, it pulls the refined GBRs toward its centres.
  RmAlignOptions strong = o;
  strong.canonical_prior_weight = 5.0;
  EXPECT_TRUE(RefineRmAlignment(m, sweep, rm1, rm2, in, strong, &again).R21 == r.R21);
  RmRefineInput pulled = in;
  Gbr far1 = set.g1, far2 = set.g2;
  far1.lambda *= 2.5;
  far2.lambda *= 2.5;
  far1.mu += 0.8;
  pulled.prior_g1 = far1;
  pulled.prior_g2 = far2;
  const RmAlignResult p = RefineRmAlignment(m, sweep, rm1, rm2, pulled, strong, &again);
  ASSERT_TRUE(p.refined);
  auto dist = [](const Gbr& a, const Gbr& b) {
    return std::hypot(a.mu - b.mu, a.nu - b.nu, std::log(a.lambda / b.lambda));
  };
  EXPECT_LT(dist(p.g1, far1), 0.5 * dist(r.g1, far1)) << "prior-free " << dist(r.g1, far1) << ", pulled " << dist(p.g1, far1);
  EXPECT_LT(dist(p.g2, far2), 0.5 * dist(r.g2, far2)) << "prior-free " << dist(r.g2, far2) << ", pulled " << dist(p.g2, far2);
}

TEST(RmRotationSearch, FindsTheRotationOfTwoMirrorSpheresFromTheirRmsAlone) {
  // No step 1, no rows: two undistorted mirror spheres 30 deg apart; the rotation comes from the
  // environment the two RMs share. The grid is 15 / 7.5 deg; the refinement must do better.
  const Mat3 R21 = RotationFromAxisAngle(Vec3(0.4, -0.7, 0.3).normalized() * DegToRad(30.0));
  const RmGrid rm1 = SphereRm(Mat3::Identity(), Gbr{}), rm2 = SphereRm(R21.transpose(), Gbr{});
  const RmRotationSearchResult r = SearchRmRotation(rm1, rm2);
  ASSERT_TRUE(r.ok) << r.message;
  const double err = RotationErrorDeg(r.R21, R21);
  std::printf("[rm rotation search] error %.2f deg, score %.3f, %d evaluations\n", err, r.score, r.evaluations);
  EXPECT_LT(err, 3.0);
  EXPECT_GT(r.score, RmAlignmentScore(rm1, rm2, Gbr{}, Mat3::Identity(), Gbr{}));
  // Without the refinement the answer is a grid point, within a grid step of the truth.
  RmRotationSearchOptions coarse;
  coarse.refine_evals = 0;
  const RmRotationSearchResult g = SearchRmRotation(rm1, rm2, {}, coarse);
  ASSERT_TRUE(g.ok);
  EXPECT_LT(RotationErrorDeg(g.R21, R21), 15.0);
  RmRotationSearchOptions bad;
  bad.step_deg = 0.0;
  EXPECT_THROW(SearchRmRotation(rm1, rm2, {}, bad), std::invalid_argument);
  EXPECT_THROW(SearchRmRotation(rm1, RmGrid{}), std::invalid_argument);
}

// The widths of an ellipsoid's orthographic silhouette (semi-axes abc, object-to-camera rotation
// R) in the layout of shape/silhouette.h MaskWidths: entry k along (cos a, sin a), a = k pi / bins.
std::vector<double> EllipsoidWidths(const Vec3& abc, const Mat3& R, int bins = 720) {
  const Mat3 M = R * abc.cwiseProduct(abc).asDiagonal() * R.transpose();
  std::vector<double> w(bins);
  for (int k = 0; k < bins; ++k) {
    const double a = kPi * k / bins;
    const Vec3 u(std::cos(a), std::sin(a), 0.0);
    w[k] = 2.0 * std::sqrt(u.dot(M * u));
  }
  return w;
}

TEST(RmRotationSearch, KeepsToTheSilhouettesWidthCurveAndTheAnglePrior) {
  // Two mirror spheres 30 deg apart, with the widths of an ellipsoid seen by the same two cameras
  // (x1 = R21 x2). The true (phi, theta) lie on the width curve; the search on the curve finds the
  // rotation and meets the constraint; the angle prior bounds the answer.
  const Mat3 R21 = RotationFromAxisAngle(Vec3(0.4, -0.7, 0.3).normalized() * DegToRad(30.0));
  const RmGrid rm1 = SphereRm(Mat3::Identity(), Gbr{}), rm2 = SphereRm(R21.transpose(), Gbr{});
  const Mat3 R_obj = RotationFromAxisAngle(Vec3(0.2, 0.9, -0.3).normalized() * DegToRad(40.0));
  RmRotationSearchOptions s;
  s.widths1 = EllipsoidWidths(Vec3(30.0, 45.0, 60.0), R_obj);
  s.widths2 = EllipsoidWidths(Vec3(30.0, 45.0, 60.0), R21.transpose() * R_obj);
  const EulerZXZ e = RotationToEulerZXZ(R21);
  EXPECT_LT(WidthMismatch(s.widths1, s.widths2, e.phi, e.theta), 1e-3);
  // The curve at the true phi holds the true theta, and every theta on it meets the constraint.
  const std::vector<double> thetas = WidthCurveThetas(s.widths1, s.widths2, e.phi);
  ASSERT_FALSE(thetas.empty());
  double nearest = 1e9;
  for (const double t : thetas) {
    EXPECT_LT(WidthMismatch(s.widths1, s.widths2, e.phi, t), 1e-3);
    nearest = std::min(nearest, std::abs(WrapAngle(t - e.theta)));
  }
  EXPECT_LT(RadToDeg(nearest), 0.5);
  const RmRotationSearchResult r = SearchRmRotation(rm1, rm2, {}, s);
  ASSERT_TRUE(r.ok) << r.message;
  const double err = RotationErrorDeg(r.R21, R21);
  std::printf("[rm rotation search on the width curve] error %.2f deg, mismatch %.5f, %d evaluations\n", err,
              r.silhouette_mismatch, r.evaluations);
  EXPECT_LT(err, 3.0);
  EXPECT_GE(r.silhouette_mismatch, 0.0);
  EXPECT_LT(r.silhouette_mismatch, 0.005);
  // A prior of 20 deg rules the truth out: the answer stays within it.
  RmRotationSearchOptions near = s;
  near.max_angle_deg = 20.0;
  const RmRotationSearchResult b = SearchRmRotation(rm1, rm2, {}, near);
  if (b.ok) {
    EXPECT_LE(RotationErrorDeg(b.R21, Mat3::Identity()), 20.0 + 1e-6);
  }
  // Without widths there is no mismatch to report; one-sided widths and bad bounds are refused.
  EXPECT_EQ(SearchRmRotation(rm1, rm2).silhouette_mismatch, -1.0);
  RmRotationSearchOptions one = s;
  one.widths2.clear();
  EXPECT_THROW(SearchRmRotation(rm1, rm2, {}, one), std::invalid_argument);
  RmRotationSearchOptions zero;
  zero.max_angle_deg = 0.0;
  EXPECT_THROW(SearchRmRotation(rm1, rm2, {}, zero), std::invalid_argument);
  EXPECT_TRUE(WidthCurveThetas({}, s.widths2, 0.3).empty());
}

TEST(RmRotationSearch, CandidatesAreTheBestSeparatedGridRotations) {
  // Two undistorted mirror spheres 30 deg apart: the best grid candidate is within a grid step of
  // the truth; the candidates are at least the separation apart and ordered by score.
  const Mat3 R21 = RotationFromAxisAngle(Vec3(0.4, -0.7, 0.3).normalized() * DegToRad(30.0));
  const RmGrid rm1 = SphereRm(Mat3::Identity(), Gbr{}), rm2 = SphereRm(R21.transpose(), Gbr{});
  const std::vector<RmTransfer> c = RmRotationCandidates(rm1, rm2, Gbr{}, Gbr{}, 3, 20.0);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_LT(RotationErrorDeg(c[0].R21, R21), 15.0);
  for (size_t i = 0; i < c.size(); ++i)
    for (size_t j = i + 1; j < c.size(); ++j) {
      EXPECT_GE(RotationErrorDeg(c[i].R21, c[j].R21), 20.0 - 1e-9);
      EXPECT_GE(c[i].score, c[j].score);
    }
  EXPECT_TRUE(RmRotationCandidates(rm1, rm2, Gbr{}, Gbr{}, 0, 20.0).empty());
  EXPECT_THROW(RmRotationCandidates(rm1, rm2, Gbr{}, Gbr{}, -1, 20.0), std::invalid_argument);
  EXPECT_THROW(RmRotationCandidates(rm1, RmGrid{}, Gbr{}, Gbr{}, 3, 20.0), std::invalid_argument);
}

TEST(RmAlign, BadInputs) {
  Step1Model m;
  EXPECT_THROW(AlignRmsOverEta(m, RmGrid{}, RmGrid{}), std::invalid_argument);
  const RmGrid a = MakeRmGrid(RmLayout::kReflection, 64), b = MakeRmGrid(RmLayout::kNormal, 64);
  EXPECT_THROW(AlignRmsOverEta(m, a, b), std::invalid_argument);
  EXPECT_FALSE(AlignRmsOverEta(m, a, a).ok);  // nothing observed
  // The refinement needs a sweep and rows: without them it returns the sweep unchanged.
  const RmAlignResult none = AlignRmsOverEta(m, a, a);
  Step1Model refined;
  EXPECT_FALSE(RefineRmAlignment(m, none, a, a, RmRefineInput{}, RmAlignOptions{}, &refined).refined);
}

TEST(RmSift, MatchesAnEnvironmentRotatedAboutTheViewAxis) {
  // A rotation about the view axis rotates the RM image about its centre.
  const double ang = DegToRad(25.0);
  const Mat3 Rz = Eigen::AngleAxisd(ang, Vec3::UnitZ()).toRotationMatrix();
  const RmGrid rm1 = SphereRm(Mat3::Identity(), Gbr{}), rm2 = SphereRm(Rz, Gbr{});
  const std::vector<RmKeyMatch> m = MatchRmSift(rm1, rm2);
  ASSERT_GE(m.size(), 5u);
  int good = 0;
  for (const RmKeyMatch& k : m) {
    const Vec2 c(64.0, 64.0), d = k.p1 - c;
    const Vec2 e(std::cos(ang) * d.x() - std::sin(ang) * d.y(), std::sin(ang) * d.x() + std::cos(ang) * d.y());
    good += (c + e - k.p2).norm() < 2.0;
  }
  EXPECT_GE(good, 0.8 * m.size()) << good << " of " << m.size();
  EXPECT_THROW(MatchRmSift(rm1, MakeRmGrid(RmLayout::kReflection, 64)), std::invalid_argument);
}

}  // namespace
}  // namespace reflpose
