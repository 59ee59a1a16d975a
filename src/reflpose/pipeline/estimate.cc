#include "reflpose/pipeline/estimate.h"
#include "reflpose/shape/silhouette.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <optional>
#include <stdexcept>

#include <Eigen/Geometry>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/nn/feature_extractor.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/rmap/estimate.h"

namespace reflpose {
namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

Vec3 At(const Image& n, int x, int y) { return Vec3(n.at(x, y, 0), n.at(x, y, 1), n.at(x, y, 2)); }
void Set(Image* n, int x, int y, const Vec3& v) {
  for (int c = 0; c < 3; ++c) n->at(x, y, c) = static_cast<float>(v(c));
}

// Median luminance of both views' object pixels (one scale keeps the views comparable).
double CommonIntensityScale(const Image& a, const Image& ma, const Image& b, const Image& mb) {
  std::vector<float> lum;
  for (const auto& [im, m] : {std::pair<const Image*, const Image*>{&a, &ma}, {&b, &mb}}) {
    for (int y = 0; y < im->height; ++y)
      for (int x = 0; x < im->width; ++x) {
        if (!(m->at(x, y) > 0.5f)) continue;
        float l = 0.0f;
        for (int c = 0; c < 3; ++c) l += im->at(x, y, std::min(c, im->channels - 1)) / 3.0f;
        lum.push_back(l);
      }
  }
  if (lum.empty()) return 1.0;
  std::nth_element(lum.begin(), lum.begin() + lum.size() / 2, lum.end());
  const double s = lum[lum.size() / 2];
  return s > 1e-12 ? s : 1.0;
}

Image Scaled(const Image& im, double s) {
  Image out = im;
  for (float& v : out.data) v = static_cast<float>(v / s);
  return out;
}

void UndistortMap(Image* normals, const Image& mask, const Gbr& g) {
  for (int y = 0; y < normals->height; ++y)
    for (int x = 0; x < normals->width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      Set(normals, x, y, GbrUndistort(At(*normals, x, y), g));
    }
}

// Stacks two equally wide images vertically (samples of two views for one RM estimate).
Image StackRows(const Image& a, const Image& b) {
  Image out(a.width, a.height + b.height, a.channels);
  std::copy(a.data.begin(), a.data.end(), out.data.begin());
  std::copy(b.data.begin(), b.data.end(), out.data.begin() + a.data.size());
  return out;
}

// Normals of `normals` (view k) re-expressed as the view-j normals with the same mirror
// reflection direction: n_j = refl^-1(R_jk refl(n_k)).
Image TransferNormals(const Image& normals, const Image& mask, const Mat3& R_jk) {
  Image out(normals.width, normals.height, 3);
  for (int y = 0; y < normals.height; ++y)
    for (int x = 0; x < normals.width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const Vec3 n = At(normals, x, y);
      if (n.norm() < 1e-6) continue;
      const Vec3 l = R_jk * Reflect(n.normalized());
      Vec3 m = l + OmegaO();
      if (m.norm() < 1e-6) m = Vec3(1e-3, 0.0, -1e-3);  // the exact back direction: a rim texel
      Set(&out, x, y, m.normalized());
    }
  return out;
}

}  // namespace

Gbr ComposeGbr(const Gbr& a, const Gbr& b) {
  return Gbr{a.mu + a.lambda * b.mu, a.nu + a.lambda * b.nu, a.lambda * b.lambda};
}

EstimateOptions::EstimateOptions() {
  matcher.integrate_depth = false;
  matcher.dense_step1 = false;
  matcher.rm_align.refine_pixel_weight = 1.0;
  matcher.rm_align.refine_screen_evals = 0;
  solver.step1.depth_threshold_px = 0.0;
}

std::string EstimateOptions::Check() const {
  if (rounds < 0 || rounds > 20) return "rounds must be in [0, 20]";
  if (!(consolidate_sigma_px > 0.0)) return "consolidate_sigma_px must be > 0";
  if (threads < 1) return "threads must be >= 1";
  if (seed != "auto" && seed != "two-step") return "seed must be auto or two-step";
  if (keep_round != "last" && keep_round != "best-rm") return "keep_round must be last or best-rm";
  if (single_view.work_size != matcher.work_size) return "single-view and matcher working sizes differ";
  if (normals1.empty() != normals2.empty()) return "give both views' normal maps or neither";
  if (rm_search_candidate && (keep_round != "best-rm" || !use_rm)) return "the RM search candidate needs keep_round best-rm and the RMs";
  if (rm_search_candidate) {
    const std::string bad = rm_search.Check();
    if (!bad.empty()) return "rm_search: " + bad;
  }
  std::string s = single_view.Check();
  if (!s.empty()) return s;
  return solver.Check();
}

double ConsolidateNormals(Image* normals1, const Image& mask1, Image* normals2, const Image& mask2,
                          const std::vector<Vec2>& px1, const std::vector<Vec2>& px2, const std::vector<char>& inliers,
                          const Mat3& R21, double sigma) {
  struct Fix { Vec2 p; Vec3 w; };  // position and rotation vector of a correction
  std::vector<Fix> f1, f2;
  double sum_deg = 0.0;
  const int S = normals1->width;
  for (size_t k = 0; k < px1.size() && k < inliers.size(); ++k) {
    if (!inliers[k]) continue;
    const int x1 = std::clamp(static_cast<int>(px1[k].x()), 0, S - 1), y1 = std::clamp(static_cast<int>(px1[k].y()), 0, S - 1);
    const int x2 = std::clamp(static_cast<int>(px2[k].x()), 0, S - 1), y2 = std::clamp(static_cast<int>(px2[k].y()), 0, S - 1);
    const Vec3 a = At(*normals1, x1, y1), b = R21 * At(*normals2, x2, y2);
    if (a.norm() < 1e-6 || b.norm() < 1e-6) continue;
    const Vec3 m = (a.normalized() + b.normalized()).normalized();
    auto rotvec = [](const Vec3& from, const Vec3& to) {
      const Vec3 c = from.normalized().cross(to);
      const double s = c.norm(), ang = std::atan2(s, from.normalized().dot(to));
      return s < 1e-12 ? Vec3(Vec3::Zero()) : Vec3(c / s * ang);
    };
    const Vec3 w1 = rotvec(a, m);
    f1.push_back({px1[k], w1});
    f2.push_back({px2[k], R21.transpose() * rotvec(b, m)});  // view-2 frame
    sum_deg += RadToDeg(w1.norm());
  }
  if (f1.empty()) return 0.0;
  auto apply = [sigma](Image* n, const Image& mask, const std::vector<Fix>& fixes) {
    const double inv = 1.0 / (2.0 * sigma * sigma);
    const double cutoff = 9.0 * sigma * sigma;
    for (int y = 0; y < n->height; ++y)
      for (int x = 0; x < n->width; ++x) {
        if (!(mask.at(x, y) > 0.5f)) continue;
        Vec3 acc = Vec3::Zero();
        double ws = 0.0;
        for (const Fix& f : fixes) {
          const double dx = x + 0.5 - f.p.x(), dy = y + 0.5 - f.p.y(), d2 = dx * dx + dy * dy;
          if (d2 > cutoff) continue;
          const double w = std::exp(-d2 * inv);
          acc += w * f.w;
          ws += w;
        }
        if (ws <= 0.0) continue;
        // Normalised where matches are dense, fading to zero where they are sparse.
        const Vec3 w = acc / std::max(ws, 1.0);
        const double ang = w.norm();
        if (ang < 1e-12) continue;
        const Vec3 v = Eigen::AngleAxisd(ang, w / ang) * At(*n, x, y);
        Set(n, x, y, v.normalized());
      }
  };
  apply(normals1, mask1, f1);
  apply(normals2, mask2, f2);
  return sum_deg / f1.size();
}

void EstimateTwoViewRms(const Image& normals1, const Image& image1, const Image& mask1, const Image& normals2,
                        const Image& image2, const Image& mask2, const Mat3& R21, const RmEstimateOptions& o,
                        RmGrid* rm1, RmGrid* rm2) {
  const Image n2in1 = TransferNormals(normals2, mask2, R21);
  const Image n1in2 = TransferNormals(normals1, mask1, R21.transpose());
  const Image im = StackRows(image1, image2), mk = StackRows(mask1, mask2);
  *rm1 = EstimateRm(StackRows(normals1, n2in1), im, mk, o);
  *rm2 = EstimateRm(StackRows(n1in2, normals2), im, mk, o);
}

namespace {

// The steps EstimatePose and RmRotationFromImages share: options and inputs checked, one
// intensity scale for both views, then each view's single-view estimate (not integrated).
struct SingleViewPair {
  double intensity_scale = 1.0;
  SingleViewResult view1, view2;
  double time_s = 0.0;
};

SingleViewPair RunSingleViews(const Image& image1_in, const Image& mask1, const Image& image2_in, const Image& mask2,
                              const EstimateOptions& o, const std::function<void(const std::string&)>& say) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid estimate options: " + bad);
  ValidateViewInput(ViewInput{image1_in, mask1, {}}, "view 1", o.single_view.min_mask_pixels, false);
  ValidateViewInput(ViewInput{image2_in, mask2, {}}, "view 2", o.single_view.min_mask_pixels, false);
  SingleViewPair p;
  p.intensity_scale = o.normalize_intensity ? CommonIntensityScale(image1_in, mask1, image2_in, mask2) : 1.0;
  const auto t = std::chrono::steady_clock::now();
  SingleViewOptions sv = o.single_view;
  sv.integrate = false;  // EstimatePose integrates once, from the final normals
  sv.threads = o.threads;
  auto tell = [&](const std::string& s) {
    if (say) say(s);
  };
  if (!o.normals1.empty()) {  // given normals (EstimateOptions::normals1, normals2): no networks
    auto given = [&](const Image& image, const Image& mask, const Image& normals, const char* name) {
      ValidateViewInput(ViewInput{image, mask, normals}, name, o.single_view.min_mask_pixels, true);
      SingleViewResult r;
      const ViewInput c = CropView(ViewInput{Scaled(image, p.intensity_scale), mask, normals}, o.matcher.work_size,
                                   o.matcher.margin, &r.crop);
      r.input.image = c.image;
      r.input.mask = c.mask;
      r.input.init_normals = c.normals;
      r.net_normals = r.normals = c.normals;
      r.rm = EstimateRm(c.normals, c.image, c.mask, o.matcher.rm);
      r.normals_full = normals;
      for (int y = 0; y < mask.height; ++y)
        for (int x = 0; x < mask.width; ++x)
          if (!(mask.at(x, y) > 0.5f)) for (int k = 0; k < 3; ++k) r.normals_full.at(x, y, k) = 0.0f;
      return r;
    };
    tell("given normals: cropping both views");
    p.view1 = given(image1_in, mask1, o.normals1, "view 1");
    p.view2 = given(image2_in, mask2, o.normals2, "view 2");
  } else {
    tell("single view: view 1");
    p.view1 = EstimateSingleView(Scaled(image1_in, p.intensity_scale), mask1, sv);
    tell("single view: view 2");
    p.view2 = EstimateSingleView(Scaled(image2_in, p.intensity_scale), mask2, sv);
  }
  p.time_s = Since(t);
  char line[256];
  std::snprintf(line, sizeof line, "single view: done in %.2f s", p.time_s);
  tell(line);
  return p;
}

// EstimateOptions::rm_search_candidate: SearchRmRotation on round 0's RMs (on the masks' width
// curve when both are given), its pose scored like the rounds' (RmAlignmentScore, G1 = G2 = I).
EstimateResult::RmSearchCandidate RmSearchCandidateOf(const RmGrid& rm1, const RmGrid& rm2, const Image* mask1,
                                                      const Image* mask2, RmRotationSearchOptions search,
                                                      const RmAlignOptions& align) {
  if (mask1 && mask2) search.SetWidths(*mask1, *mask2);
  const RmRotationSearchResult sr = SearchRmRotation(rm1, rm2, align, search);
  EstimateResult::RmSearchCandidate c;
  c.ran = true;
  c.ok = sr.ok;
  c.message = sr.message;
  if (sr.ok) {
    c.R21 = sr.R21;
    c.silhouette_mismatch = sr.silhouette_mismatch;
    c.round0_rm_score = RmAlignmentScore(rm1, rm2, Gbr{}, sr.R21, Gbr{}, align);
  }
  return c;
}

// One round's solve on its matches: step 2 from the matcher's step 1 (the rotation-seeded fallback of
// supplement E when eta stays unresolved), or the w/o-RM solver for the no-rm ablation. The fallback
// may replace m's reflection rows by its own alignment's.
void SolveRound(const EstimateOptions& o, const MatchPipelineOptions& mo, MatchResult* m, EstimateRound* rr,
                SolverReport* rep, NoRmResult* nr) {
  if (o.use_rm) {
    // The RM alignment already ran step 1 on these pixel rows with these options.
    *rep = m->step1.ok ? SolveFromStep1(m->corrs, m->step1, o.solver) : SolveRelativePose(m->corrs, o.solver);
    rr->strategy = "two-step";
    if (!rep->eta_resolved && o.seed == "auto" && rr->pixel_matches >= 2) {
      // Supplement E: the w/o-RM rotation as G21, the RMs aligned from it, step 2.
      const NoRmResult seed = SolveNoRm(m->corrs, o.solver.step1);
      if (seed.ok) {
        Correspondences c = m->corrs;
        const Step1Model sm = Step1ModelFromRotation(seed.R21, c, seed.inliers);
        const RmAlignResult al = AlignRmsOverEta(sm, m->rm1, m->rm2, mo.rm_align);
        if (al.ok) {
          c.reflection = al.corrs;
          SolverReport seeded = SolveSeededByRotation(c, seed.R21, seed.inliers, o.solver);
          rr->seed_note = "two-step: " + rep->message;
          if (seeded.eta_resolved) {
            *rep = std::move(seeded);
            m->corrs = std::move(c);
            m->rm_px1 = al.px1;
            m->rm_px2 = al.px2;
            rr->strategy = "rotation-seeded";
            rr->reflection_matches = static_cast<int>(m->corrs.reflection.size());
          } else {
            rr->seed_note += "; rotation-seeded: " + seeded.message;
          }
        } else {
          rr->seed_note = "two-step: " + rep->message + "; rotation-seeded: the RMs share no plausible eta";
        }
      }
    }
    rr->ok = rep->eta_resolved;
    rr->message = rep->message;
    if (rr->ok) {
      rr->R21 = rep->R21;
      rr->g1 = rep->g1;
      rr->g2 = rep->g2;
      for (char c : rep->pixel_normal_inliers) rr->pixel_inliers += c ? 1 : 0;
      for (char c : rep->reflection_inliers) rr->reflection_inliers += c ? 1 : 0;
    }
  } else {
    *nr = rr->pixel_matches >= 2 ? SolveNoRm(m->corrs, o.solver.step1) : NoRmResult{};
    rr->ok = nr->ok;
    rr->message = nr->ok ? "" : "the w/o-RM solver found no rotation from " + std::to_string(rr->pixel_matches) + " pixel + 3D matches";
    rr->R21 = nr->R21;
    rr->pixel_inliers = nr->num_inliers;
    rr->strategy = "no-rm";
  }
}

}  // namespace

RmRotationSearchResult RmRotationFromImages(const Image& image1_in, const Image& mask1, const Image& image2_in,
                                            const Image& mask2, const EstimateOptions& o, const RmRotationSearchOptions& search) {
  const SingleViewPair v = RunSingleViews(image1_in, mask1, image2_in, mask2, o, nullptr);
  const RmGrid rm1 = EstimateRm(v.view1.normals, v.view1.input.image, v.view1.input.mask, o.matcher.rm);
  const RmGrid rm2 = EstimateRm(v.view2.normals, v.view2.input.image, v.view2.input.mask, o.matcher.rm);
  return SearchRmRotation(rm1, rm2, o.matcher.rm_align, search);
}

namespace {

// What the rounds carry from one to the next: the kept round's normals and their accumulated
// undistortion.
struct RoundState {
  ViewInput c1, c2;
  Gbr total1, total2;
};

// The answer EstimatePose keeps under keep_round "best-rm": the pose that scores best on round 0's
// RMs so far, a round's or (EstimateOptions::rm_search_candidate) the RM search's.
struct Answer {
  int round = -1;            // -1: the RM search's pose (GBRs identity, round 0's matches)
  double score = -1.0;       // EstimateRound::round0_rm_score of the pose
  MatchResult match;
  SolverReport report;
  RoundState state;          // the normals the pose goes with
  Mat3 R21 = Mat3::Identity();
};

std::string RoundName(int round) { return round == 0 ? "solve" : "joint refinement round " + std::to_string(round); }

// Joint refinement, steps (a) and (b) of a round >= 1 (paper 3.6): both normal maps undistorted by
// the kept round's GBRs (GBRs compose into *next1, *next2) and consolidated under its pose, then
// each view's RM from both views' samples.
void PrepareJointRound(const EstimateOptions& o, const MatchPipelineOptions& mo, const EstimateResult& res,
                       const RoundState& st, ViewInput* n1, ViewInput* n2, Gbr* next1, Gbr* next2, RmGrid* rm1,
                       RmGrid* rm2, EstimateRound* rr) {
  auto t = std::chrono::steady_clock::now();
  const std::vector<char>& inl = o.use_rm ? res.report.pixel_normal_inliers : res.no_rm.inliers;
  if (o.use_rm) {  // (a) undistort with this round's input GBRs
    UndistortMap(&n1->normals, n1->mask, res.report.g1);
    UndistortMap(&n2->normals, n2->mask, res.report.g2);
    *next1 = ComposeGbr(st.total1, res.report.g1);
    *next2 = ComposeGbr(st.total2, res.report.g2);
  }
  rr->mean_consolidation_deg = ConsolidateNormals(&n1->normals, n1->mask, &n2->normals, n2->mask, res.match.px1,
                                                  res.match.px2, inl, res.R21, o.consolidate_sigma_px);
  rr->time_consolidate_s = Since(t);
  t = std::chrono::steady_clock::now();
  if (o.use_rm) {  // (b) both views' samples in each RM
    EstimateTwoViewRms(n1->normals, n1->image, n1->mask, n2->normals, n2->image, n2->mask, res.R21, mo.rm, rm1, rm2);
  } else {
    *rm1 = EstimateRm(n1->normals, n1->image, n1->mask, mo.rm);
    *rm2 = EstimateRm(n2->normals, n2->image, n2->mask, mo.rm);
  }
  rr->time_rm_s = Since(t);
}

// The progress line of a finished round.
std::string RoundLine(const EstimateRound& rr, double round_s) {
  char line[320];
  if (rr.ok) {
    const EulerZXZ e = RotationToEulerZXZ(rr.R21);
    std::snprintf(line, sizeof line,
                  "%s (%s): %d pixel+3D matches (%d inliers), %d reflection (%d inliers), euler zxz (%.1f, %.1f, %.1f) deg, change %.2f deg, %.2f s",
                  RoundName(rr.round).c_str(), rr.strategy.c_str(), rr.pixel_matches, rr.pixel_inliers,
                  rr.reflection_matches, rr.reflection_inliers, RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta),
                  rr.change_deg, round_s);
  } else {
    std::snprintf(line, sizeof line, "%s failed: %s", RoundName(rr.round).c_str(), rr.message.c_str());
  }
  return line;
}

// The best-rm answer in place of the last round's: returns the note that says so.
std::string AdoptAnswer(Answer&& best, double best_round_score, EstimateResult* res, RoundState* st) {
  char line[256];
  const bool from_search = best.round < 0;
  if (from_search) {
    std::snprintf(line, sizeof line, "the RM search's pose is kept: it scores best on round 0's RMs (%.4f against %.4f)",
                  best.score, best_round_score);
  } else {
    std::snprintf(line, sizeof line, "round %d's pose is kept: it scores best on round 0's RMs (%.4f)", best.round, best.score);
  }
  res->ok = true;
  res->kept_round = best.round;
  res->match = std::move(best.match);
  res->report = std::move(best.report);  // the RM search's: GBRs identity, no inliers, no translation
  if (from_search) res->no_rm = NoRmResult{};
  *st = std::move(best.state);
  res->R21 = best.R21;
  return line;
}

// After the rounds: the message, the final GBRs and normals (undistorted by the last solve too),
// their RMs and the silhouette check of the pose.
void FinishEstimate(const EstimateOptions& o, const MatchPipelineOptions& mo, const Image& mask1, const Image& mask2,
                    const std::string& kept_note, RoundState st, EstimateResult* res,
                    const std::function<void(const std::string&)>& say) {
  if (!res->ok) {
    res->message = res->rounds.empty() ? "no round ran" : res->rounds.front().message;
  } else if (!kept_note.empty()) {
    res->message = kept_note;
  } else if (res->rounds.back().ok == false) {
    res->message = "joint refinement round " + std::to_string(res->rounds.back().round) + " failed (" +
                   res->rounds.back().message + "); the pose of round " + std::to_string(res->rounds.back().round - 1) +
                   " is kept";
  }
  if (res->ok && o.use_rm) {
    res->g1 = ComposeGbr(st.total1, res->report.g1);
    res->g2 = ComposeGbr(st.total2, res->report.g2);
    UndistortMap(&st.c1.normals, st.c1.mask, res->report.g1);
    UndistortMap(&st.c2.normals, st.c2.mask, res->report.g2);
  }
  res->normals1 = st.c1.normals;
  res->normals2 = st.c2.normals;
  if (res->ok && o.use_rm) {  // the final normals' two-view RMs
    EstimateTwoViewRms(st.c1.normals, st.c1.image, st.c1.mask, st.c2.normals, st.c2.image, st.c2.mask, res->R21, mo.rm,
                       &res->rm1, &res->rm2);
  } else {  // one view's samples each
    res->rm1 = EstimateRm(st.c1.normals, st.c1.image, st.c1.mask, mo.rm);
    res->rm2 = EstimateRm(st.c2.normals, st.c2.image, st.c2.mask, mo.rm);
  }
  if (res->ok && !res->view1.crop.clipped && !res->view2.crop.clipped) {
    const EulerZXZ e = RotationToEulerZXZ(res->R21);
    res->silhouette_mismatch = WidthMismatch(MaskWidths(mask1), MaskWidths(mask2), e.phi, e.theta);
    char line[240];
    std::snprintf(line, sizeof line, "silhouette check: the masks' widths along the rotation axis differ by %.1f%%%s",
                  100.0 * res->silhouette_mismatch,
                  res->silhouette_mismatch > kSilhouetteMismatchWarning ? " (more than 2%: the pose is likely wrong)" : "");
    say(line);
  }
}

}  // namespace

EstimateResult EstimatePose(const Image& image1_in, const Image& mask1, const Image& image2_in, const Image& mask2,
                            const EstimateOptions& o, const std::function<void(const std::string&)>& progress) {
  auto say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  const auto t_total = std::chrono::steady_clock::now();
  EstimateResult res;
  {
    SingleViewPair v = RunSingleViews(image1_in, mask1, image2_in, mask2, o, say);
    res.intensity_scale = v.intensity_scale;
    res.view1 = std::move(v.view1);
    res.view2 = std::move(v.view2);
    res.time_single_view_s = v.time_s;
  }
  MatchPipelineOptions mo = o.matcher;
  mo.threads = o.threads;
  mo.align_solver = o.solver;
  if (!o.use_rm) mo.rm_matcher = "none";
  mo.normal_extractor = FeatureExtractor::Load(mo.normal_model, o.threads);  // once for every round

  RoundState st;  // the kept round's normals, with the accumulated undistortion of the network normals
  st.c1 = ViewInput{res.view1.input.image, res.view1.input.mask, res.view1.normals};
  st.c2 = ViewInput{res.view2.input.image, res.view2.input.mask, res.view2.normals};
  const RoundState round0 = st;                   // round 0's normals (the RM search's answer keeps them)
  RmGrid round0_rm1, round0_rm2;                  // what keep_round "best-rm" scores every answer on
  MatchResult round0_match;
  std::optional<Answer> best;
  const bool best_rm = o.keep_round == "best-rm" && o.use_rm;
  for (int round = 0; round <= o.rounds; ++round) {
    EstimateRound rr;
    rr.round = round;
    ViewInput n1 = st.c1, n2 = st.c2;  // this round's normals (kept only if the round succeeds)
    Gbr next1 = st.total1, next2 = st.total2;
    RmGrid rm1, rm2;
    const auto t_round = std::chrono::steady_clock::now();
    if (round == 0) {
      const auto t = std::chrono::steady_clock::now();
      rm1 = EstimateRm(n1.normals, n1.image, n1.mask, mo.rm);
      rm2 = EstimateRm(n2.normals, n2.image, n2.mask, mo.rm);
      rr.time_rm_s = Since(t);
    } else {
      say("joint refinement round " + std::to_string(round) + "/" + std::to_string(o.rounds) + ": consolidating the normal maps");
      PrepareJointRound(o, mo, res, st, &n1, &n2, &next1, &next2, &rm1, &rm2, &rr);
    }
    // (c) match and solve.
    say(round == 0 ? std::string("matching") : "joint refinement round " + std::to_string(round) + ": matching");
    auto t = std::chrono::steady_clock::now();
    MatchResult m = MatchCropped(n1, res.view1.crop, std::move(rm1), n2, res.view2.crop, std::move(rm2), mo);
    rr.time_match_s = Since(t);
    if (round == 0 && o.use_rm) {
      round0_rm1 = m.rm1;
      round0_rm2 = m.rm2;
      if (o.rm_search_candidate) round0_match = m;
    }
    rr.pixel_matches = static_cast<int>(m.corrs.pixel_normal.size());
    rr.reflection_matches = static_cast<int>(m.corrs.reflection.size());
    rr.match_note = m.note;
    t = std::chrono::steady_clock::now();
    SolverReport rep;
    NoRmResult nr;
    SolveRound(o, mo, &m, &rr, &rep, &nr);
    rr.time_solve_s = Since(t);
    if (rr.ok && res.ok) rr.change_deg = RotationErrorDeg(rr.R21, res.R21);  // against the previous round's pose
    if (rr.ok && o.use_rm && !round0_rm1.empty()) {
      rr.round0_rm_score = RmAlignmentScore(round0_rm1, round0_rm2, ComposeGbr(next1, rr.g1), rr.R21, ComposeGbr(next2, rr.g2),
                                            mo.rm_align);
    }
    const double round_s = Since(t_round);
    if (round == 0) {
      res.time_match_s = rr.time_rm_s + rr.time_match_s;
      res.time_solve_s = rr.time_solve_s;
    } else {
      res.time_joint_s += round_s;
    }
    say(RoundLine(rr, round_s));
    res.rounds.push_back(rr);
    if (!rr.ok) {  // keep the last round that solved (its matches are shown when none did)
      if (!res.ok) res.match = std::move(m);
      break;
    }
    st.c1 = std::move(n1);
    st.c2 = std::move(n2);
    st.total1 = next1;
    st.total2 = next2;
    res.match = std::move(m);
    res.report = std::move(rep);
    res.no_rm = std::move(nr);
    res.R21 = rr.R21;
    res.ok = true;
    res.kept_round = round;
    if (best_rm && (!best || rr.round0_rm_score > best->score))
      best = Answer{round, rr.round0_rm_score, res.match, res.report, st, res.R21};
  }
  const double best_round_score = best ? best->score : -1.0;
  if (o.rm_search_candidate && best_rm && !round0_rm1.empty()) {  // the RM search competes with the rounds
    say("RM search: the rotation from round 0's RMs alone");
    const auto t_search = std::chrono::steady_clock::now();
    const bool widths = !res.view1.crop.clipped && !res.view2.crop.clipped;
    res.rm_search = RmSearchCandidateOf(round0_rm1, round0_rm2, widths ? &mask1 : nullptr, widths ? &mask2 : nullptr,
                                        o.rm_search, mo.rm_align);
    const EstimateResult::RmSearchCandidate& cand = res.rm_search;
    res.time_joint_s += Since(t_search);
    char line[256];
    std::snprintf(line, sizeof line, "RM search: %s, score on round 0's RMs %.4f (best round %.4f), %.2f s",
                  cand.ok ? "solved" : cand.message.c_str(), cand.round0_rm_score, best_round_score, Since(t_search));
    say(line);
    if (cand.ok && cand.round0_rm_score > -1.0 && (!best || cand.round0_rm_score > best->score)) {
      res.rm_search.kept = true;
      best = Answer{-1, cand.round0_rm_score, std::move(round0_match), SolverReport{}, round0, cand.R21};
    }
  }
  std::string kept_note;  // the best-rm answer replaces the last round's when it is another
  if (best && (best->round < 0 || best->round != res.kept_round)) {
    kept_note = AdoptAnswer(std::move(*best), best_round_score, &res, &st);
    say(kept_note);
  }
  FinishEstimate(o, mo, mask1, mask2, kept_note, std::move(st), &res, say);
  res.time_total_s = Since(t_total);
  return res;
}

}  // namespace reflpose
