#include "reflpose/pipeline/baselines.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "reflpose/core/rotation.h"
#include "reflpose/io/display.h"
#include "reflpose/solver/combined_transform.h"

namespace reflpose {
namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Tone-mapped 8-bit grey image and 8-bit mask (the display encoding of matches.png).
cv::Mat Grey8(const Image& im) {
  const Image d = DisplayRgb(im, false);
  cv::Mat m(d.height, d.width, CV_8UC1);
  for (int y = 0; y < d.height; ++y)
    for (int x = 0; x < d.width; ++x)
      m.at<unsigned char>(y, x) = static_cast<unsigned char>(
          std::lround(255.0f * std::clamp((d.at(x, y, 0) + d.at(x, y, 1) + d.at(x, y, 2)) / 3.0f, 0.0f, 1.0f)));
  return m;
}
cv::Mat Mask8(const Image& mask) {
  cv::Mat m(mask.height, mask.width, CV_8UC1);
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x) m.at<unsigned char>(y, x) = mask.at(x, y) > 0.5f ? 255 : 0;
  return m;
}

// SIFT matches inside the masks with the ratio test and a mutual check.
void SiftMatches(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2, double ratio,
                 std::vector<cv::Point2d>* p1, std::vector<cv::Point2d>* p2) {
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  std::vector<cv::KeyPoint> k1, k2;
  cv::Mat d1, d2;
  sift->detectAndCompute(Grey8(image1), Mask8(mask1), k1, d1);
  sift->detectAndCompute(Grey8(image2), Mask8(mask2), k2, d2);
  if (k1.size() < 2 || k2.size() < 2) return;
  cv::BFMatcher bf(cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> m12, m21;
  bf.knnMatch(d1, d2, m12, 2);
  bf.knnMatch(d2, d1, m21, 1);
  for (const auto& m : m12) {
    if (m.size() < 2 || m[0].distance > ratio * m[1].distance) continue;
    if (m21[m[0].trainIdx].empty() || m21[m[0].trainIdx][0].trainIdx != m[0].queryIdx) continue;
    p1->push_back(k1[m[0].queryIdx].pt);
    p2->push_back(k2[m[0].trainIdx].pt);
  }
}

cv::Matx33d Intrinsics(const Image& im, double factor) {
  const double f = factor * std::max(im.width, im.height);
  return cv::Matx33d(f, 0, 0.5 * im.width, 0, f, 0.5 * im.height, 0, 0, 1);
}

// Sum of squared Sampson errors of x2^T E x1 = 0 (normalised coordinates, scaled to px by f).
double SampsonCost(const Mat3& E, const std::vector<Vec3>& x1, const std::vector<Vec3>& x2, double f) {
  double s = 0.0;
  for (size_t i = 0; i < x1.size(); ++i) {
    const Vec3 Ex1 = E * x1[i], Etx2 = E.transpose() * x2[i];
    const double r = x2[i].dot(Ex1);
    const double d = Ex1.x() * Ex1.x() + Ex1.y() * Ex1.y() + Etx2.x() * Etx2.x() + Etx2.y() * Etx2.y();
    s += d > 1e-18 ? std::min(r * r / d * f * f, 100.0) : 100.0;  // truncated at 10 px
  }
  return s;
}

// For x2 = R x1 + t (camera 1 to camera 2): t minimising sum (t . (R x1 x x2))^2, |t| = 1,
// and the Sampson cost of E = [t]x R.
double PerspectiveCost(const Mat3& R, const std::vector<Vec3>& x1, const std::vector<Vec3>& x2, double f) {
  Eigen::MatrixXd A(x1.size(), 3);
  for (size_t i = 0; i < x1.size(); ++i) A.row(i) = (R * x1[i]).cross(x2[i]).transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Vec3 t = svd.matrixV().col(2);
  Mat3 tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return SampsonCost(tx * R, x1, x2, f);
}

// The shared start of the SIFT baselines: matches inside the masks, at least `need` of them.
bool StartSift(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2, double ratio, size_t need,
               const char* who, BaselineResult* r, std::vector<cv::Point2d>* p1, std::vector<cv::Point2d>* p2) {
  SiftMatches(image1, mask1, image2, mask2, ratio, p1, p2);
  r->matches = static_cast<int>(p1->size());
  if (p1->size() >= need) return true;
  r->message = "SIFT found " + std::to_string(p1->size()) + " matches (" + who + " needs " + std::to_string(need) + ")";
  return false;
}

}  // namespace

BaselineResult SiftEssentialBaseline(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                                     const BaselineOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  BaselineResult r;
  std::vector<cv::Point2d> p1, p2;
  if (!StartSift(image1, mask1, image2, mask2, o.ratio, 5, "the essential matrix", &r, &p1, &p2)) {
    r.time_s = Since(t0);
    return r;
  }
  cv::setRNGSeed(static_cast<int>(o.seed));
  const cv::Matx33d K = Intrinsics(image1, o.focal_factor);
  cv::Mat inl;
  const cv::Mat E = cv::findEssentialMat(p1, p2, K, cv::RANSAC, 0.999, o.ransac_px, inl);
  if (E.empty() || E.rows != 3) {
    r.message = "no essential matrix from " + std::to_string(p1.size()) + " SIFT matches";
    r.time_s = Since(t0);
    return r;
  }
  cv::Mat R, t;
  r.inliers = cv::recoverPose(E.rowRange(0, 3), p1, p2, K, R, t, inl);
  if (r.inliers < 5) {
    r.message = "recoverPose kept " + std::to_string(r.inliers) + " of " + std::to_string(p1.size()) + " SIFT matches";
    r.time_s = Since(t0);
    return r;
  }
  Mat3 R12;  // x2 = R12 x1 + t
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R12(i, j) = R.at<double>(i, j);
  r.R21 = R12.transpose();
  r.ok = true;
  r.time_s = Since(t0);
  return r;
}

BaselineResult OrthoSfmBaseline(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                                const BaselineOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  BaselineResult r;
  std::vector<cv::Point2d> p1, p2;
  if (!StartSift(image1, mask1, image2, mask2, o.ratio, 6, "orthographic SfM", &r, &p1, &p2)) {
    r.time_s = Since(t0);
    return r;
  }
  const int n = r.matches;
  std::vector<Vec2> uv1(n), uv2(n);
  for (int i = 0; i < n; ++i) {
    uv1[i] = Vec2(p1[i].x, p1[i].y);
    uv2[i] = Vec2(p2[i].x, p2[i].y);
  }
  // (phi, theta, offset) by RANSAC on the orthographic constraint.
  auto fit = [&](const std::vector<int>& idx, PhiTheta* pt, double* offset) {
    std::vector<Vec2> a, b;
    for (int i : idx) { a.push_back(uv1[i]); b.push_back(uv2[i]); }
    const auto s = SeedPhiThetaFromPixels(a, b);
    if (!s) return false;
    *pt = *s;
    double off = 0.0;
    for (int i : idx) off += PixelResidual(uv1[i], uv2[i], pt->phi, pt->theta, 0.0);
    *offset = off / idx.size();
    return true;
  };
  auto inliers_of = [&](const PhiTheta& pt, double off) {
    std::vector<int> in;
    for (int i = 0; i < n; ++i)
      if (std::abs(PixelResidual(uv1[i], uv2[i], pt.phi, pt.theta, off)) < o.ortho_threshold_px) in.push_back(i);
    return in;
  };
  std::mt19937_64 rng(o.seed);
  std::vector<int> best;
  PhiTheta best_pt;
  for (int it = 0; it < o.ortho_iterations; ++it) {
    std::vector<int> s;
    while (s.size() < 4) {
      const int k = static_cast<int>(rng() % n);
      if (std::find(s.begin(), s.end(), k) == s.end()) s.push_back(k);
    }
    PhiTheta pt;
    double off;
    if (!fit(s, &pt, &off)) continue;
    std::vector<int> in = inliers_of(pt, off);
    if (in.size() > best.size()) { best = std::move(in); best_pt = pt; }
  }
  if (best.size() < 6) {
    r.message = "orthographic RANSAC kept " + std::to_string(best.size()) + " of " + std::to_string(n) + " SIFT matches (need 6)";
    r.time_s = Since(t0);
    return r;
  }
  double off;
  if (fit(best, &best_pt, &off)) best = inliers_of(best_pt, off);
  r.inliers = static_cast<int>(best.size());
  // eta by the perspective model on the inliers. The shifted copy (phi + pi, theta + pi)
  // fits the orthographic constraint equally; both are tried.
  const cv::Matx33d K = Intrinsics(image1, o.focal_factor);
  const double f = K(0, 0);
  std::vector<Vec3> x1, x2;
  for (int i : best) {
    x1.push_back(Vec3((uv1[i].x() - K(0, 2)) / f, (uv1[i].y() - K(1, 2)) / f, 1.0));
    x2.push_back(Vec3((uv2[i].x() - K(0, 2)) / f, (uv2[i].y() - K(1, 2)) / f, 1.0));
  }
  double best_cost = 1e300;
  for (int flip = 0; flip < 2; ++flip) {
    const double phi = best_pt.phi + flip * M_PI, theta = best_pt.theta + flip * M_PI;
    auto cost = [&](double eta) { return PerspectiveCost(EulerZXZToRotation(phi, eta, theta).transpose(), x1, x2, f); };
    double be = 0.0, bc = 1e300;
    for (int d = 1; d < 180; ++d) {
      const double c = cost(DegToRad(d));
      if (c < bc) { bc = c; be = DegToRad(d); }
    }
    double lo = be - DegToRad(1.0), hi = be + DegToRad(1.0);  // golden-section polish
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int k = 0; k < 40; ++k) {
      const double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
      if (cost(a) < cost(b)) hi = b; else lo = a;
    }
    const double eta = 0.5 * (lo + hi), c = cost(eta);
    if (c < best_cost) {
      best_cost = c;
      r.R21 = EulerZXZToRotation(phi, eta, theta);
    }
  }
  r.ok = true;
  r.time_s = Since(t0);
  return r;
}

BaselineResult ColmapBaseline(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                              const BaselineOptions& o) {
  namespace fs = std::filesystem;
  const auto t0 = std::chrono::steady_clock::now();
  BaselineResult r;
  auto fail = [&](const std::string& m) {
    r.message = m;
    r.time_s = Since(t0);
    return r;
  };
  if (std::system((o.colmap + " help > /dev/null 2>&1").c_str()) != 0) {
    return fail("COLMAP not runnable ('" + o.colmap + "'; scripts/setup.sh installs Debian's colmap)");
  }
  if (o.work_dir.empty()) return fail("colmap baseline needs a work directory");
  const fs::path w(o.work_dir);
  fs::remove_all(w);
  fs::create_directories(w / "images");
  fs::create_directories(w / "masks");
  fs::create_directories(w / "sparse");
  const cv::Mat g1 = Grey8(image1), g2 = Grey8(image2);
  cv::imwrite((w / "images" / "view1.png").string(), g1);
  cv::imwrite((w / "images" / "view2.png").string(), g2);
  cv::imwrite((w / "masks" / "view1.png.png").string(), Mask8(mask1));  // COLMAP: <image name>.png, 0 = ignored
  cv::imwrite((w / "masks" / "view2.png.png").string(), Mask8(mask2));
  const std::string q = "'", log = " >> " + q + (w / "colmap.log").string() + q + " 2>&1";
  const std::string env = "QT_QPA_PLATFORM=offscreen ";
  const std::string db = q + (w / "db.db").string() + q;
  const std::string cmds[] = {
      env + o.colmap + " feature_extractor --database_path " + db + " --image_path " + q + (w / "images").string() + q +
          " --ImageReader.mask_path " + q + (w / "masks").string() + q +
          " --ImageReader.single_camera 1 --ImageReader.camera_model SIMPLE_PINHOLE --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2",
      env + o.colmap + " exhaustive_matcher --database_path " + db + " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2",
      env + o.colmap + " mapper --database_path " + db + " --image_path " + q + (w / "images").string() + q + " --output_path " + q +
          (w / "sparse").string() + q + " --Mapper.num_threads 2",
  };
  for (const std::string& c : cmds) std::system((c + log).c_str());
  const fs::path model = w / "sparse" / "0";
  if (!fs::exists(model / "images.bin") && !fs::exists(model / "images.txt")) {
    fs::remove_all(w);
    return fail("COLMAP reconstructed no model (mapper: no initial pair)");
  }
  std::system((env + o.colmap + " model_converter --input_path " + q + model.string() + q + " --output_path " + q + model.string() + q +
               " --output_type TXT" + log).c_str());
  std::ifstream in(model / "images.txt");
  std::string line;
  Mat3 Rk[2];
  bool got[2] = {false, false};
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    int id, cam;
    double qw, qx, qy, qz, tx, ty, tz;
    std::string name;
    if (!(ss >> id >> qw >> qx >> qy >> qz >> tx >> ty >> tz >> cam >> name)) continue;
    const int k = name == "view1.png" ? 0 : name == "view2.png" ? 1 : -1;
    if (k >= 0) {
      Rk[k] = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
      got[k] = true;
    }
    std::getline(in, line);  // the points line
  }
  fs::remove_all(w);
  if (!got[0] || !got[1]) return fail("COLMAP registered fewer than both images");
  r.R21 = Rk[0] * Rk[1].transpose();
  r.ok = true;
  r.time_s = Since(t0);
  return r;
}

}  // namespace reflpose
