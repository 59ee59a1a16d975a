#include "reflpose/io/image_io.h"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

namespace reflpose {
namespace {

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/image_io_test_" + std::to_string(getpid()) + "_" + name;
}

Image Ramp(int w, int h, float scale) {
  Image img(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = scale * float(std::pow(2.0, (x + 3 * y + k) % 20 - 10));
  return img;
}

TEST(ImageIo, ExrFloatRoundTripExact) {
  const Image img = Ramp(17, 9, 3.0f);
  const std::string p = TempPath("f.exr");
  WriteExr(p, img);
  const Image back = ReadExr(p);
  ASSERT_EQ(back.width, 17);
  ASSERT_EQ(back.height, 9);
  ASSERT_EQ(back.channels, 3);
  for (size_t i = 0; i < img.data.size(); ++i) EXPECT_EQ(back.data[i], img.data[i]);
  std::remove(p.c_str());
}

TEST(ImageIo, ExrHalfRoundTripWithinHalfPrecision) {
  const Image img = Ramp(8, 8, 1.0f);
  const std::string p = TempPath("h.exr");
  WriteExr(p, img, /*half_float=*/true);
  const Image back = ReadExr(p);
  for (size_t i = 0; i < img.data.size(); ++i) EXPECT_NEAR(back.data[i], img.data[i], 1e-3 * img.data[i]);
  std::remove(p.c_str());
}

TEST(ImageIo, ExrGreyIsReplicated) {
  Image g(4, 3, 1);
  for (size_t i = 0; i < g.data.size(); ++i) g.data[i] = float(i);
  const std::string p = TempPath("y.exr");
  WriteExr(p, g);
  const Image back = ReadExr(p);
  ASSERT_EQ(back.channels, 3);
  EXPECT_EQ(back.at(3, 2, 0), 11.0f);
  EXPECT_EQ(back.at(3, 2, 2), 11.0f);
  std::remove(p.c_str());
}

TEST(ImageIo, HdrRoundTripWithinRgbePrecision) {
  Image img = Ramp(40, 5, 7.0f);  // width >= 8: RLE scanlines
  img.at(3, 2, 0) = img.at(3, 2, 1) = img.at(3, 2, 2) = 0.0f;
  const std::string p = TempPath("a.hdr");
  WriteHdr(p, img);
  const Image back = ReadHdr(p);
  ASSERT_EQ(back.width, 40);
  ASSERT_EQ(back.height, 5);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 40; ++x) {
      const float m = std::max({img.at(x, y, 0), img.at(x, y, 1), img.at(x, y, 2)});
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(back.at(x, y, k), img.at(x, y, k), 0.01 * m + 1e-30);
    }
  std::remove(p.c_str());
}

TEST(ImageIo, PngSrgbRoundTripAndMask) {
  Image img(16, 4, 3);
  for (int x = 0; x < 16; ++x)
    for (int y = 0; y < 4; ++y)
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = x / 15.0f;
  const std::string p = TempPath("c.png");
  WritePng(p, img);
  const Image back = ReadPng(p, true);
  ASSERT_EQ(back.channels, 3);
  for (int x = 0; x < 16; ++x) EXPECT_NEAR(back.at(x, 1, 0), x / 15.0f, 0.01f);
  Image m(5, 1, 1);
  m.data = {0.0f, 0.49f, 0.51f, 0.9f, 1.0f};
  const std::string pm = TempPath("m.png");
  WriteMask(pm, m);
  const Image mb = ReadMask(pm);
  EXPECT_EQ(mb.data, (std::vector<float>{0, 0, 1, 1, 1}));
  std::remove(p.c_str());
  std::remove(pm.c_str());
}

TEST(ImageIo, MaskOfZerosAndOnesIsRefusedWithAReason) {
  // A boolean array written as 8-bit (0 / 1): under the > 127 rule it would be an empty mask.
  Image m(4, 1, 1);
  m.data = {0.0f, 1.0f / 255.0f, 1.0f / 255.0f, 0.0f};
  const std::string p = TempPath("m01.png");
  WritePng(p, m, false);
  try {
    ReadMask(p);
    ADD_FAILURE() << "a 0 / 1 mask was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("holds only the values 0 and 1"), std::string::npos) << e.what();
  }
  // Values up to 2, or all zero, follow the rule: nothing above 127.
  m.data = {0.0f, 2.0f / 255.0f, 1.0f / 255.0f, 0.0f};
  WritePng(p, m, false);
  EXPECT_EQ(ReadMask(p).data, (std::vector<float>{0, 0, 0, 0}));
  m.data = {0.0f, 0.0f, 0.0f, 0.0f};
  WritePng(p, m, false);
  EXPECT_EQ(ReadMask(p).data, (std::vector<float>{0, 0, 0, 0}));
  std::remove(p.c_str());
}

TEST(ImageIo, MaskOfACutOutIsItsAlpha) {
  // A cut-out: bright colours everywhere (red above 127), the object in the alpha.
  cv::Mat rgba(2, 3, CV_8UC4, cv::Scalar(200, 200, 200, 0));
  rgba.at<cv::Vec4b>(1, 2)[3] = 255;
  rgba.at<cv::Vec4b>(0, 0)[3] = 128;
  const std::string p = TempPath("cut.png");
  ASSERT_TRUE(cv::imwrite(p, rgba));
  EXPECT_EQ(ReadMask(p).data, (std::vector<float>{1, 0, 0, 0, 0, 1}));
  // Opaque everywhere: the colour (red, OpenCV's third channel) holds the mask.
  cv::Mat opaque(1, 3, CV_8UC4, cv::Scalar(0, 0, 0, 255));
  opaque.at<cv::Vec4b>(0, 1)[2] = 255;
  ASSERT_TRUE(cv::imwrite(p, opaque));
  EXPECT_EQ(ReadMask(p).data, (std::vector<float>{0, 1, 0}));
  std::remove(p.c_str());
}

TEST(ImageIo, MissingAndCorruptFilesThrowWithPath) {
  const std::string missing = TempPath("missing.exr");
  try {
    ReadImageLinear(missing);
    FAIL() << "expected a throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos);
  }
  const std::string bad = TempPath("bad.hdr");
  std::ofstream(bad) << "not an hdr file\n";
  EXPECT_THROW(ReadHdr(bad), std::runtime_error);
  const std::string bad_exr = TempPath("bad.exr");
  std::ofstream(bad_exr) << "garbage";
  EXPECT_THROW(ReadExr(bad_exr), std::runtime_error);
  EXPECT_THROW(ReadImageLinear(TempPath("x.bmp")), std::runtime_error);
  std::remove(bad.c_str());
  std::remove(bad_exr.c_str());
}

TEST(ImageIo, ReadsBlenderStudioLightIfInstalled) {
  const std::string p = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  if (!std::ifstream(p)) GTEST_SKIP() << "blender-data not installed";
  const Image img = ReadExr(p);
  EXPECT_EQ(img.width, 2 * img.height);
  EXPECT_EQ(img.channels, 3);
}

}  // namespace
}  // namespace reflpose
