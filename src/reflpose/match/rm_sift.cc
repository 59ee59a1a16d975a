#include "reflpose/match/rm_sift.h"

#include <algorithm>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace reflpose {
namespace {

// 8-bit tone-mapped luminance (1st-99th percentile of the valid texels) and the eroded
// keypoint mask, both upsampled.
void ToneMap(const RmGrid& rm, const RmSiftOptions& o, cv::Mat* img, cv::Mat* mask) {
  const int s = rm.size();
  cv::Mat lum(s, s, CV_32F, cv::Scalar(0)), conf(s, s, CV_32F, cv::Scalar(0)), disk(s, s, CV_8U, cv::Scalar(0));
  std::vector<float> v;
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!rm.InDisk(i, j)) continue;
      const float l = 0.2126f * rm.rgb.at(j, i, 0) + 0.7152f * rm.rgb.at(j, i, 1) + 0.0722f * rm.rgb.at(j, i, 2);
      lum.at<float>(i, j) = std::log1p(std::max(l, 0.0f));
      conf.at<float>(i, j) = rm.confidence.at(j, i);
      disk.at<uint8_t>(i, j) = 255;
    }
  }
  // Observed regions: the confidence averaged over 7x7 texels (single unobserved texels
  // between samples are filled and harmless), away from the disk's rim.
  cv::Mat local;
  cv::blur(conf, local, cv::Size(7, 7));
  cv::erode(disk, disk, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
  cv::Mat valid = (local >= o.min_local_confidence) & disk;
  for (int i = 0; i < s; ++i)
    for (int j = 0; j < s; ++j)
      if (valid.at<uint8_t>(i, j)) v.push_back(lum.at<float>(i, j));
  float lo = 0.0f, hi = 1.0f;
  if (v.size() > 10) {
    std::sort(v.begin(), v.end());
    lo = v[v.size() / 100];
    hi = std::max(v[v.size() * 99 / 100], lo + 1e-6f);
  }
  cv::Mat u8;
  lum.convertTo(u8, CV_8U, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
  cv::resize(u8, *img, cv::Size(s * o.upsample, s * o.upsample), 0, 0, cv::INTER_LINEAR);
  cv::resize(valid, *mask, cv::Size(s * o.upsample, s * o.upsample), 0, 0, cv::INTER_NEAREST);
}

}  // namespace

std::string RmSiftOptions::Check() const {
  if (upsample < 1 || upsample > 8) return "upsample must be in 1..8";
  if (!(ratio > 0 && ratio <= 1)) return "ratio must be in (0, 1]";
  if (max_features < 1) return "max_features must be >= 1";
  return "";
}

std::vector<RmKeyMatch> MatchRmSift(const RmGrid& rm1, const RmGrid& rm2, const RmSiftOptions& o) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid RM SIFT options: " + bad);
  if (rm1.empty() || rm2.empty() || rm1.size() != rm2.size()) throw std::invalid_argument("RM SIFT: RMs must be non-empty and of one size");
  if (rm1.layout != RmLayout::kReflection || rm2.layout != RmLayout::kReflection) {
    throw std::invalid_argument("RM SIFT: RMs must be in the reflection layout");
  }
  cv::Mat i1, m1, i2, m2;
  ToneMap(rm1, o, &i1, &m1);
  ToneMap(rm2, o, &i2, &m2);
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(o.max_features, 3, o.contrast_threshold);
  std::vector<cv::KeyPoint> k1, k2;
  cv::Mat d1, d2;
  sift->detectAndCompute(i1, m1, k1, d1);
  sift->detectAndCompute(i2, m2, k2, d2);
  std::vector<RmKeyMatch> out;
  if (k1.size() < 2 || k2.size() < 2) return out;
  cv::BFMatcher bf(cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> f12, f21;
  bf.knnMatch(d1, d2, f12, 2);
  if (o.mutual) bf.knnMatch(d2, d1, f21, 1);
  const double u = o.upsample;
  for (const auto& m : f12) {
    if (m.size() < 2 || m[0].distance >= o.ratio * m[1].distance) continue;
    if (o.mutual && (f21[m[0].trainIdx].empty() || f21[m[0].trainIdx][0].trainIdx != m[0].queryIdx)) continue;
    RmKeyMatch r;
    // OpenCV keypoints: pixel centres at integers; ours at +0.5, in texels of the RM.
    r.p1 = Vec2((k1[m[0].queryIdx].pt.x + 0.5) / u, (k1[m[0].queryIdx].pt.y + 0.5) / u);
    r.p2 = Vec2((k2[m[0].trainIdx].pt.x + 0.5) / u, (k2[m[0].trainIdx].pt.y + 0.5) / u);
    r.distance = m[0].distance;
    out.push_back(r);
  }
  return out;
}

}  // namespace reflpose
