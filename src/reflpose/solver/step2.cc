#include "reflpose/solver/step2.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

double NowS() {
  using C = std::chrono::steady_clock;
  return std::chrono::duration<double>(C::now().time_since_epoch()).count();
}

GbrBounds Bounds(const Step2Options& o) { return GbrBounds{o.max_abs_mu_nu, o.max_abs_log_lambda}; }

// g2 without s_reg (the pure data term), used for the final sub-grid polish: s_reg only
// breaks near-ties between basins; inside a basin it would bias eta away from the data.
double DataScore(const Correspondences& corrs, const Step1Model& m, double eta,
                 const Step2Options& opt) {
  const std::optional<Decomposition> d = DecomposeG21(
      m.G21, m.angles.phi, eta, m.angles.theta, opt.max_recompose_sq_error);
  if (!d || !Bounds(opt).Contains(d->g1) || !Bounds(opt).Contains(d->g2)) return -1.0;
  return ScoreReflections(corrs, d->R21, d->g1, d->g2,
                          DegToRad(opt.reflection_threshold_deg), nullptr);
}

// Golden-section maximisation of f on [a, b].
template <typename F>
double GoldenMax(F f, double a, double b, double tol) {
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - g * (b - a), d = a + g * (b - a);
  double fc = f(c), fd = f(d);
  while (b - a > tol) {
    if (fc >= fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = f(d);
    }
  }
  return 0.5 * (a + b);
}

}  // namespace

double EvaluateEta(const Correspondences& corrs, const Step1Model& m, double eta,
                   const Step2Options& opt, Decomposition* dec) {
  const std::optional<Decomposition> d = DecomposeG21(
      m.G21, m.angles.phi, eta, m.angles.theta, opt.max_recompose_sq_error);
  if (!d || !Bounds(opt).Contains(d->g1) || !Bounds(opt).Contains(d->g2)) return -1.0;
  const double data = ScoreReflections(corrs, d->R21, d->g1, d->g2,
                                       DegToRad(opt.reflection_threshold_deg), nullptr);
  if (dec) *dec = *d;
  return std::pow(GbrRegularizer(d->g1, d->g2), opt.sreg_exponent) * data;
}

Step2Result RunStep2(const Correspondences& corrs, const Step1Model& m,
                     const Step2Options& opt) {
  const double t0 = NowS();
  Step2Result res;
  if (corrs.reflection.empty()) {
    res.message = "no reflection correspondences: eta (and so R21, G1, G2) cannot be resolved";
    res.time_s = NowS() - t0;
    return res;
  }
  // Coarse sweep over the full circle; eta = 0 and 180 deg are degenerate (no decomposition).
  const int nc = static_cast<int>(std::round(360.0 / opt.coarse_step_deg));
  res.coarse_eta_deg.resize(nc);
  res.coarse_score.resize(nc);
  for (int k = 0; k < nc; ++k) {
    const double eta_deg = k * opt.coarse_step_deg;
    const double s = EvaluateEta(corrs, m, DegToRad(eta_deg), opt, nullptr);
    ++res.num_evaluated;
    if (s < 0.0) ++res.num_rejected;
    res.coarse_eta_deg[k] = eta_deg;
    res.coarse_score[k] = std::max(s, 0.0);
  }
  // Local maxima of the (circular) coarse curve, best first.
  std::vector<int> peaks;
  for (int k = 0; k < nc; ++k) {
    const double s = res.coarse_score[k];
    if (s <= 0.0) continue;
    if (s >= res.coarse_score[(k + nc - 1) % nc] && s >= res.coarse_score[(k + 1) % nc]) {
      peaks.push_back(k);
    }
  }
  if (peaks.empty()) {
    res.message = "no eta gives a valid decomposition of G21 that explains any reflection correspondence";
    res.time_s = NowS() - t0;
    return res;
  }
  std::sort(peaks.begin(), peaks.end(),
            [&](int a, int b) { return res.coarse_score[a] > res.coarse_score[b]; });
  if (static_cast<int>(peaks.size()) > opt.num_candidates) peaks.resize(opt.num_candidates);

  // Each candidate is refined on ever finer grids (step / 10 per level, +-1 old step)
  // down to fine_step_deg.
  double best_eta = 0.0, best_score = -1.0;
  for (int k : peaks) {
    double center = DegToRad(res.coarse_eta_deg[k]);
    double cscore = res.coarse_score[k];
    double step = opt.coarse_step_deg;
    while (step > opt.fine_step_deg * (1.0 + 1e-9)) {
      const double prev = step;
      step = std::max(step / 10.0, opt.fine_step_deg);
      const int nf = static_cast<int>(std::ceil(prev / step));
      const double c0 = center;
      for (int j = -nf; j <= nf; ++j) {
        const double eta = c0 + DegToRad(j * step);
        const double s = EvaluateEta(corrs, m, eta, opt, nullptr);
        ++res.num_evaluated;
        if (s < 0.0) ++res.num_rejected;
        if (s > cscore) {
          cscore = s;
          center = eta;
        }
      }
    }
    if (cscore > best_score) {
      best_score = cscore;
      best_eta = center;
    }
  }
  // Polish inside the basin on the data term alone (see DataScore).
  const double hw = DegToRad(opt.polish_half_width_deg);
  const double tol = DegToRad(opt.polish_tolerance_deg);
  const double polished = GoldenMax(
      [&](double e) { return DataScore(corrs, m, e, opt); }, best_eta - hw, best_eta + hw, tol);
  if (DataScore(corrs, m, polished, opt) >= DataScore(corrs, m, best_eta, opt)) {
    best_eta = polished;
  }
  Decomposition dec;
  res.score = EvaluateEta(corrs, m, best_eta, opt, &dec);
  if (res.score < 0.0) {
    res.message = "refined eta has no valid decomposition";
    res.time_s = NowS() - t0;
    return res;
  }
  res.eta = WrapAngle(best_eta);
  res.decomposition = dec;
  ScoreReflections(corrs, dec.R21, dec.g1, dec.g2, DegToRad(opt.reflection_threshold_deg),
                   &res.inliers);
  res.num_inliers = static_cast<int>(std::count(res.inliers.begin(), res.inliers.end(), 1));
  res.ok = res.num_inliers >= opt.min_inliers;
  if (!res.ok) res.message = "no reflection correspondence agrees with any eta";
  res.time_s = NowS() - t0;
  return res;
}

}  // namespace reflpose
