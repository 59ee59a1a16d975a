#include "reflpose/render/sampling.h"

namespace reflpose {

Distribution1D::Distribution1D(const std::vector<double>& f) : func_(f), cdf_(f.size() + 1, 0.0) {
  const int n = int(f.size());
  for (int i = 0; i < n; ++i) cdf_[i + 1] = cdf_[i] + std::max(0.0, func_[i]) / n;
  integral_ = cdf_[n];
  if (integral_ <= 0.0) {  // all zero: fall back to uniform
    for (int i = 0; i < n; ++i) {
      func_[i] = 1.0;
      cdf_[i + 1] = double(i + 1) / n;
    }
    integral_ = 0.0;
  } else {
    for (int i = 1; i <= n; ++i) cdf_[i] /= integral_;
  }
  guide_.assign(n + 1, 0);
  int i = 0;
  for (int k = 0; k <= n; ++k) {
    const double u = double(k) / n;
    while (i + 1 <= n && cdf_[i + 1] <= u) ++i;
    guide_[k] = i;
  }
}

double Distribution1D::Sample(double u, double* pdf, int* offset) const {
  const int n = int(func_.size());
  // Largest index with cdf_[i] <= u.
  const int k = std::clamp(int(u * n), 0, n - 1);
  const int lo = guide_.empty() ? 0 : guide_[k], hi = guide_.empty() ? n : std::min(n, guide_[k + 1] + 1);
  int i = int(std::upper_bound(cdf_.begin() + lo, cdf_.begin() + hi + 1, u) - cdf_.begin()) - 1;
  i = std::clamp(i, 0, n - 1);
  while (i < n - 1 && cdf_[i + 1] - cdf_[i] <= 0.0) ++i;  // skip empty cells
  if (offset) *offset = i;
  const double width = cdf_[i + 1] - cdf_[i];
  const double du = width > 0 ? (u - cdf_[i]) / width : 0.5;
  if (pdf) *pdf = Pdf(i);
  return std::min((i + std::clamp(du, 0.0, 1.0)) / n, 0x1.fffffffffffffp-1);
}

Distribution2D::Distribution2D(const std::vector<double>& f, int nu, int nv) : nu_(nu), nv_(nv) {
  conditional_.reserve(nv);
  std::vector<double> marg(nv);
  for (int v = 0; v < nv; ++v) {
    conditional_.emplace_back(std::vector<double>(f.begin() + size_t(v) * nu, f.begin() + size_t(v + 1) * nu));
    marg[v] = conditional_.back().integral();
  }
  marginal_ = Distribution1D(marg);
}

Vec2 Distribution2D::Sample(double u0, double u1, double* pdf) const {
  double pdf_v, pdf_u;
  int v_cell;
  const double v = marginal_.Sample(u1, &pdf_v, &v_cell);
  const double u = conditional_[v_cell].Sample(u0, &pdf_u, nullptr);
  if (pdf) *pdf = pdf_u * pdf_v;
  return Vec2(u, v);
}

double Distribution2D::Pdf(double u, double v) const {
  const int iu = std::clamp(int(u * nu_), 0, nu_ - 1);
  const int iv = std::clamp(int(v * nv_), 0, nv_ - 1);
  return conditional_[iv].Pdf(iu) * marginal_.Pdf(iv);
}

}  // namespace reflpose
