#include "reflpose/solver/combined_transform.h"

#include <Eigen/QR>
#include <Eigen/SVD>
#include <cmath>

namespace reflpose {

std::optional<PhiTheta> SeedPhiThetaFromPixels(const std::vector<Vec2>& uv1,
                                               const std::vector<Vec2>& uv2) {
  const int n = static_cast<int>(uv1.size());
  if (n < 4 || uv2.size() != uv1.size()) return std::nullopt;
  Vec2 m1 = Vec2::Zero(), m2 = Vec2::Zero();
  for (int i = 0; i < n; ++i) {
    m1 += uv1[i];
    m2 += uv2[i];
  }
  m1 /= n;
  m2 /= n;
  Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
  double scale = 0.0;
  for (int i = 0; i < n; ++i) {
    const Vec2 a = uv1[i] - m1, b = uv2[i] - m2;
    const Eigen::Vector4d row(a.x(), a.y(), -b.x(), -b.y());
    AtA += row * row.transpose();
    scale += row.squaredNorm();
  }
  if (scale <= 0.0) return std::nullopt;
  Eigen::JacobiSVD<Eigen::Matrix4d> svd(AtA, Eigen::ComputeFullV);
  const Eigen::Vector4d s = svd.singularValues();
  // The third singular value must carry signal, otherwise the null space is >= 2-D.
  if (s(2) < 1e-12 * s(0)) return std::nullopt;
  const Eigen::Vector4d x = svd.matrixV().col(3);
  PhiTheta pt;
  pt.phi = std::atan2(x(1), x(0));
  pt.theta = std::atan2(x(3), x(2));
  return pt;
}

std::optional<Mat3> EstimateG21Linear(const std::vector<Vec3>& n1, const std::vector<Vec3>& n2,
                                      const std::optional<PhiTheta>& phi_theta) {
  const int n = static_cast<int>(n1.size());
  if (n < 4 || n2.size() != n1.size()) return std::nullopt;
  // Row-major vec(G): g = (g11 g12 g13 g21 ... g33). [a]_x (G b) = 0 gives three rows,
  // rank two; all three are kept for symmetry.
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (int i = 0; i < n; ++i) {
    const Vec3& a = n1[i];
    const Vec3& b = n2[i];
    Eigen::Matrix<double, 3, 9> rows = Eigen::Matrix<double, 3, 9>::Zero();
    // (G b)_k = sum_j g_kj b_j -> coefficient block for row k of G is b^T.
    // cross(a, Gb) = (a_y (Gb)_z - a_z (Gb)_y, a_z (Gb)_x - a_x (Gb)_z, a_x (Gb)_y - a_y (Gb)_x)
    rows.block<1, 3>(0, 6) = a.y() * b.transpose();
    rows.block<1, 3>(0, 3) = -a.z() * b.transpose();
    rows.block<1, 3>(1, 0) = a.z() * b.transpose();
    rows.block<1, 3>(1, 6) = -a.x() * b.transpose();
    rows.block<1, 3>(2, 3) = a.x() * b.transpose();
    rows.block<1, 3>(2, 0) = -a.y() * b.transpose();
    AtA += rows.transpose() * rows;
  }
  Eigen::Matrix<double, 9, 1> g;
  if (!phi_theta) {
    Eigen::JacobiSVD<Eigen::Matrix<double, 9, 9>> svd(AtA, Eigen::ComputeFullV);
    const auto s = svd.singularValues();
    if (s(7) < 1e-12 * s(0)) return std::nullopt;
    g = svd.matrixV().col(8);
  } else {
    const double cp = std::cos(phi_theta->phi), sp = std::sin(phi_theta->phi);
    const double ct = std::cos(phi_theta->theta), st = std::sin(phi_theta->theta);
    Eigen::Matrix<double, 2, 9> C = Eigen::Matrix<double, 2, 9>::Zero();
    C(0, 6) = ct;  // (G w)_z = 0
    C(0, 7) = st;
    C(1, 0) = -sp * ct;  // (G w)_xy parallel to (cos phi, sin phi)
    C(1, 1) = -sp * st;
    C(1, 3) = cp * ct;
    C(1, 4) = cp * st;
    // Basis of the null space of C: the last 7 columns of Q from QR of C^T.
    Eigen::HouseholderQR<Eigen::Matrix<double, 9, 2>> qr(C.transpose());
    const Eigen::Matrix<double, 9, 9> Q = qr.householderQ();
    const Eigen::Matrix<double, 9, 7> B = Q.rightCols<7>();
    const Eigen::Matrix<double, 7, 7> M = B.transpose() * AtA * B;
    Eigen::JacobiSVD<Eigen::Matrix<double, 7, 7>> svd(M, Eigen::ComputeFullV);
    const auto s = svd.singularValues();
    if (s(5) < 1e-12 * s(0)) return std::nullopt;
    g = B * svd.matrixV().col(6);
  }
  Mat3 G;
  G << g(0), g(1), g(2), g(3), g(4), g(5), g(6), g(7), g(8);
  if (!G.allFinite()) return std::nullopt;
  return G;
}

bool NormalizeG21(Mat3* G21, PhiTheta* phi_theta) {
  Mat3& G = *G21;
  const double det = G.determinant();
  if (!std::isfinite(det) || std::abs(det) < 1e-300) return false;
  if (det < 0.0) G = -G;
  const double r3 = std::hypot(G(2, 0), G(2, 1));
  if (r3 < 1e-12 * G.norm()) return false;
  // Third row ~ sin(eta)/lambda1 (-sin theta, cos theta).
  const double theta = std::atan2(-G(2, 0), G(2, 1));
  const Vec3 w(std::cos(theta), std::sin(theta), 0.0);
  const Vec3 y = G * w;
  const double k = std::hypot(y.x(), y.y());
  if (!(k > 0.0) || !std::isfinite(k)) return false;
  G /= k;
  phi_theta->theta = theta;
  phi_theta->phi = std::atan2(y.y(), y.x());
  return true;
}

}  // namespace reflpose
