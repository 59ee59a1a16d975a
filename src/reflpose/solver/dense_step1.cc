#include "reflpose/solver/dense_step1.h"

#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "reflpose/solver/cost_functions.h"
#include "reflpose/solver/point_transform.h"
#include "reflpose/solver/scores.h"

namespace reflpose {
namespace {

using DepthGrid = ceres::Grid2D<float, 1>;
using NormalGrid = ceres::Grid2D<float, 3>;
using DepthInterp = ceres::BiCubicInterpolator<DepthGrid>;
using NormalInterp = ceres::BiCubicInterpolator<NormalGrid>;

// Mask pixels whose (2 erode + 1)^2 neighbourhood lies inside the mask.
std::vector<char> ErodedMask(const Image& mask, int erode) {
  const int W = mask.width, H = mask.height;
  std::vector<char> in(size_t(W) * H, 0);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      bool ok = true;
      for (int dy = -erode; dy <= erode && ok; ++dy) {
        for (int dx = -erode; dx <= erode && ok; ++dx) {
          const int xx = x + dx, yy = y + dy;
          ok = xx >= 0 && yy >= 0 && xx < W && yy < H && mask.at(xx, yy) > 0.5f;
        }
      }
      in[size_t(y) * W + x] = ok ? 1 : 0;
    }
  }
  return in;
}

// A view-2 pixel's distorted point and normal, both in input units.
struct DenseRow {
  Vec3 p2, n2;
};

// 4 residuals: sqrt(w) [(D1(P1') - P1'_z) / depth_scale, normal_weight (n1(P1') - Norm(G21 n2'))]
// with P1' = A P2' + t, D1 and n1 read by bicubic interpolation at P1's crop position.
struct DenseResidual {
  DenseResidual(const DenseRow& row, const DepthInterp* d1, const NormalInterp* n1, const DenseStep1View& v1,
                double sw, double depth_scale, double normal_weight)
      : row_(row), d1_(d1), n1_(n1), x0_(v1.x0), y0_(v1.y0), s1_(v1.scale), sw_(sw), ds_(depth_scale), nw_(normal_weight) {}

  template <typename T>
  struct Terms {
    Eigen::Matrix<T, 3, 3> A, G21;
  };
  template <typename T>
  static Terms<T> MakeTerms(const T* x) {
    const ModelMatrices<T> m = MakeModelMatrices(x);
    Terms<T> o;
    o.A = m.G1T.transpose() * m.R21 * m.G2iT.transpose();
    o.G21 = m.G1iT * m.R21 * m.G2T;
    return o;
  }

  template <typename T>
  bool operator()(const T* x, const T* t, T* r) const {
    thread_local ParamCache<T, Terms<T>> cache;
    const Terms<T>& m = cache.Get(x, MakeTerms<T>);
    Eigen::Matrix<T, 3, 1> P1 = m.A * row_.p2.cast<T>();
    for (int k = 0; k < 3; ++k) P1(k) += t[k];
    // Crop position (pixel centres at +0.5) -> grid (row, column) of the centres.
    const T cx = (P1(0) - T(x0_)) / T(s1_) - T(0.5);
    const T cy = (P1(1) - T(y0_)) / T(s1_) - T(0.5);
    T d;
    d1_->Evaluate(cy, cx, &d);
    r[0] = T(sw_ / ds_) * (d * T(s1_) - P1(2));
    Eigen::Matrix<T, 3, 1> n;
    n1_->Evaluate(cy, cx, n.data());
    // Off the mask during a step the interpolated normal can vanish: no NaN (the loss caps it).
    using std::sqrt;
    n = n / sqrt(n.squaredNorm() + T(1e-12));
    const Eigen::Matrix<T, 3, 1> a = Normalized<T>(m.G21 * row_.n2.cast<T>());
    for (int k = 0; k < 3; ++k) r[1 + k] = T(sw_ * nw_) * (n(k) - a(k));
    return true;
  }

  DenseRow row_;
  const DepthInterp* d1_;
  const NormalInterp* n1_;
  double x0_, y0_, s1_, sw_, ds_, nw_;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t k = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

}  // namespace

std::string DenseStep1Options::Check() const {
  if (rounds < 0) return "dense step-1 rounds must be >= 0";
  if (stride < 1) return "dense step-1 stride must be >= 1";
  if (erode_px < 2) return "dense step-1 erosion must be >= 2 px (bicubic support)";
  if (!(weight > 0.0) || !(depth_scale_px > 0.0) || !(normal_weight >= 0.0) || !(loss_scale > 0.0))
    return "dense step-1 weight, depth scale and loss scale must be > 0, normal weight >= 0";
  if (!(gate_depth_px > 0.0) || !(gate_normal_deg > 0.0)) return "dense step-1 gates must be > 0";
  if (min_rows < 4) return "dense step-1 min_rows must be >= 4";
  if (max_iterations < 1) return "dense step-1 max_iterations must be >= 1";
  return "";
}

bool DenseRefineStep1(const Correspondences& corrs, const std::vector<char>& inliers, const DenseStep1View& v1,
                      const DenseStep1View& v2, const Step1Options& step1, const DenseStep1Options& o, Step1Model* m,
                      DenseStep1Stats* stats, std::vector<PixelNormalCorr>* dense_rows) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument(bad);
  for (const DenseStep1View* v : {&v1, &v2}) {
    if (!v->normals || !v->mask || !v->depth || v->normals->channels != 3 || v->mask->channels != 1 ||
        v->depth->channels != 1 || v->normals->width != v->mask->width || v->normals->height != v->mask->height ||
        v->depth->width != v->mask->width || v->depth->height != v->mask->height || !(v->scale > 0.0))
      throw std::invalid_argument("DenseRefineStep1: each view needs normals (3 ch), mask and depth (1 ch) of one size");
  }
  DenseStep1Stats st;
  const int W1 = v1.mask->width, H1 = v1.mask->height;
  const std::vector<char> in1 = ErodedMask(*v1.mask, o.erode_px);
  const std::vector<char> in2 = ErodedMask(*v2.mask, 1);
  std::vector<DenseRow> candidates;
  for (int y = 0; y < v2.mask->height; y += o.stride) {
    for (int x = 0; x < v2.mask->width; x += o.stride) {
      if (!in2[size_t(y) * v2.mask->width + x]) continue;
      DenseRow r;
      r.p2 = Vec3(v2.x0 + (x + 0.5) * v2.scale, v2.y0 + (y + 0.5) * v2.scale, v2.depth->at(x, y) * v2.scale);
      r.n2 = Vec3(v2.normals->at(x, y, 0), v2.normals->at(x, y, 1), v2.normals->at(x, y, 2));
      if (!(r.n2.norm() > 0.5)) continue;
      r.n2.normalize();
      candidates.push_back(r);
    }
  }
  const DepthGrid dgrid(v1.depth->data.data(), 0, H1, 0, W1);
  const NormalGrid ngrid(v1.normals->data.data(), 0, H1, 0, W1);
  const DepthInterp dinterp(dgrid);
  const NormalInterp ninterp(ngrid);
  const double cos_gate = std::cos(DegToRad(o.gate_normal_deg));

  // The rows landing inside view 1's eroded mask under (A, t), with their depth residuals.
  auto select = [&](const Step1Model& model, const Vec3& t, std::vector<DenseRow>* rows, std::vector<double>* res) {
    rows->clear();
    res->clear();
    const Mat3 A = PointTransformOfG21(model.G21);
    for (const DenseRow& r : candidates) {
      const Vec3 P1 = A * r.p2 + t;
      const double cx = (P1.x() - v1.x0) / v1.scale, cy = (P1.y() - v1.y0) / v1.scale;
      const int ix = static_cast<int>(std::floor(cx)), iy = static_cast<int>(std::floor(cy));
      if (ix < 0 || iy < 0 || ix >= W1 || iy >= H1 || !in1[size_t(iy) * W1 + ix]) continue;
      double d, n[3];
      dinterp.Evaluate(cy - 0.5, cx - 0.5, &d);
      ninterp.Evaluate(cy - 0.5, cx - 0.5, n);
      const Vec3 n1 = Vec3(n[0], n[1], n[2]).normalized();
      const Vec3 a = (model.G21 * r.n2).normalized();
      if (n1.dot(a) < cos_gate) continue;
      rows->push_back(r);
      res->push_back(d * v1.scale - P1.z());
    }
  };

  Step1Model cur = *m;
  std::vector<char> inl = inliers;
  // The first selection's t: the matched inliers' median offset (where the refit starts too);
  // later rounds select with the previous refit's t.
  // Rows without depths (step 1 run without depth) read the views' depth maps at their pixels.
  Vec3 t;
  {
    auto depth_at = [](const DenseStep1View& v, const Vec2& uv, double* d) {
      const int x = static_cast<int>(std::floor((uv.x() - v.x0) / v.scale));
      const int y = static_cast<int>(std::floor((uv.y() - v.y0) / v.scale));
      if (x < 0 || y < 0 || x >= v.mask->width || y >= v.mask->height || !(v.mask->at(x, y) > 0.5f)) return false;
      *d = v.depth->at(x, y) * v.scale;
      return true;
    };
    std::vector<PixelNormalCorr> with_depth;
    for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
      if (!inl[i]) continue;
      PixelNormalCorr c = corrs.pixel_normal[i];
      if (c.HasDepth() || (depth_at(v1, c.uv1, &c.d1) && depth_at(v2, c.uv2, &c.d2))) with_depth.push_back(c);
    }
    if (with_depth.size() < 4 || !MedianPointOffset(with_depth, PointTransformOfG21(cur.G21), &t)) return false;
  }
  for (int round = 0; round < o.rounds; ++round) {
    std::vector<DenseRow> rows, sel;
    std::vector<double> res;
    select(cur, t, &rows, &res);
    if (static_cast<int>(rows.size()) < o.min_rows) break;
    const double med = Median(res);
    std::vector<double> dev;
    for (size_t i = 0; i < rows.size(); ++i) {
      if (std::abs(res[i] - med) <= o.gate_depth_px) sel.push_back(rows[i]);
      dev.push_back(std::abs(res[i] - med));
    }
    if (round == 0) st.depth_mad_before = Median(dev);
    if (static_cast<int>(sel.size()) < o.min_rows) break;
    const double sw = std::sqrt(o.weight / static_cast<double>(sel.size()));
    std::vector<std::unique_ptr<ceres::LossFunction>> losses;
    auto extra = [&](ceres::Problem* problem, double* x, double* tt) {
      // The refit's t starts at the inliers' median offset; the dense rows see the same t.
      for (const DenseRow& r : sel) {
        auto* cost = new ceres::AutoDiffCostFunction<DenseResidual, 4, kNumParams, 3>(
            new DenseResidual(r, &dinterp, &ninterp, v1, sw, o.depth_scale_px, o.normal_weight));
        losses.push_back(std::make_unique<ceres::SoftLOneLoss>(sw * o.loss_scale));
        problem->AddResidualBlock(cost, losses.back().get(), x, tt);
      }
    };
    Step1Model next = cur;
    Vec3 next_t;
    Step1Options refit = step1;
    refit.refine_max_iterations = o.max_iterations;
    if (!RefineStep1(corrs, inl, refit, &next, extra, &next_t)) {
      if (round == 0) return false;
      break;
    }
    // The matched rows' hard inliers under the new model (the next round's refit uses them).
    std::vector<char> next_inl;
    ScoreStep1(corrs, next, step1.pixel_threshold_px, DegToRad(step1.normal_threshold_deg), &next_inl,
               step1.depth_threshold_px);
    if (std::count(next_inl.begin(), next_inl.end(), 1) < std::max(4, step1.min_inliers)) {
      if (round == 0) return false;
      break;
    }
    cur = next;
    t = next_t;
    inl = std::move(next_inl);
    st.rounds = round + 1;
    st.rows = static_cast<int>(sel.size());
  }
  if (st.rounds == 0) return false;
  {  // The final model's spread of depth residuals on its own selection (diagnostic), its rows.
    std::vector<DenseRow> rows;
    std::vector<double> res, dev;
    select(cur, t, &rows, &res);
    const double med = Median(res);
    for (double e : res) dev.push_back(std::abs(e - med));
    st.depth_mad_after = Median(dev);
    if (dense_rows) {
      dense_rows->clear();
      const Mat3 A = PointTransformOfG21(cur.G21);
      for (size_t i = 0; i < rows.size(); ++i) {
        if (std::abs(res[i] - med) > o.gate_depth_px) continue;
        const Vec3 P1 = A * rows[i].p2 + t;
        const double cx = (P1.x() - v1.x0) / v1.scale, cy = (P1.y() - v1.y0) / v1.scale;
        double d, n[3];
        dinterp.Evaluate(cy - 0.5, cx - 0.5, &d);
        ninterp.Evaluate(cy - 0.5, cx - 0.5, n);
        PixelNormalCorr c;
        c.uv1 = P1.head<2>();
        c.uv2 = rows[i].p2.head<2>();
        c.n1 = Vec3(n[0], n[1], n[2]).normalized();
        c.n2 = rows[i].n2;
        c.d1 = d * v1.scale;
        c.d2 = rows[i].p2.z();
        dense_rows->push_back(c);
      }
    }
  }
  *m = cur;
  if (stats) *stats = st;
  return true;
}

}  // namespace reflpose
