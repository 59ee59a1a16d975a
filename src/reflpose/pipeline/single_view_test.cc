#include "reflpose/pipeline/single_view.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "reflpose/nn/sfs_net.h"

namespace reflpose {
namespace {

namespace fs = std::filesystem;

// An off-centre shaded sphere in a non-square image.
void Sphere(int w, int h, double cx, double cy, double r, Image* image, Image* mask, Image* normals) {
  *image = Image(w, h, 3);
  *mask = Image(w, h, 1);
  *normals = Image(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double a = (x + 0.5 - cx) / r, b = (y + 0.5 - cy) / r;
      if (a * a + b * b > 0.95) continue;
      const double z = -std::sqrt(1.0 - a * a - b * b);
      mask->at(x, y) = 1.0f;
      normals->at(x, y, 0) = a;
      normals->at(x, y, 1) = b;
      normals->at(x, y, 2) = z;
      for (int c = 0; c < 3; ++c) image->at(x, y, c) = static_cast<float>(0.5 + 0.3 * a - 0.2 * z);
    }
}

class SingleView : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() / ("reflpose_single_view_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    model_ = (dir_ / "model.pt").string();
    torch::manual_seed(1);
    SfsNet net(SfsNetOptions{});
    SaveSfsNet(net, model_);
    Sphere(200, 150, 120.0, 70.0, 50.0, &image_, &mask_, &normals_);
    o_.model = model_;
    o_.threads = 1;
    o_.depth.iterations_per_level = 20;
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
  std::string model_;
  Image image_, mask_, normals_;
  SingleViewOptions o_;
};

TEST_F(SingleView, OutputsInTheInputFrameAndSize) {
  const SingleViewResult r = EstimateSingleView(image_, mask_, o_);
  ASSERT_EQ(r.normals_full.width, 200);
  ASSERT_EQ(r.normals_full.height, 150);
  ASSERT_EQ(r.depth_full.width, 200);
  int inside = 0;
  for (int y = 0; y < 150; ++y)
    for (int x = 0; x < 200; ++x) {
      const Vec3 n(r.normals_full.at(x, y, 0), r.normals_full.at(x, y, 1), r.normals_full.at(x, y, 2));
      if (mask_.at(x, y) > 0.5f) {
        EXPECT_NEAR(n.norm(), 1.0, 1e-4);
        ++inside;
      } else {
        EXPECT_EQ(n.norm(), 0.0);
        EXPECT_EQ(r.depth_full.at(x, y), 0.0f);
      }
    }
  EXPECT_GT(inside, 5000);
  EXPECT_EQ(r.rm.size(), SfsDefaultRmSize());
  const std::vector<std::string> files = WriteSingleViewOutputs(r, mask_, dir_.string(), "v1_");
  for (const char* f : {"v1_normal.exr", "v1_normal.png", "v1_rm_reflection.exr", "v1_rm_normal.png", "v1_depth.exr", "v1_shape.ply"}) {
    EXPECT_TRUE(fs::exists(dir_ / f)) << f;
  }
  EXPECT_EQ(files.size(), 9u);
}

TEST_F(SingleView, DeterministicRuns) {
  o_.depth.iterations_per_level = 5;
  const SingleViewResult a = EstimateSingleView(image_, mask_, o_), b = EstimateSingleView(image_, mask_, o_);
  EXPECT_EQ(a.normals_full.data, b.normals_full.data);
  EXPECT_EQ(a.rm.rgb.data, b.rm.rgb.data);
}

TEST_F(SingleView, UncropRecoversASmoothField) {
  Crop c;
  const ViewInput cv = CropView(ViewInput{image_, mask_, normals_}, 128, 0.05, &c);
  const Image back = UncropToInput(cv.normals, cv.mask, c, mask_, true);
  double err = 0.0;
  int n = 0;
  for (int y = 0; y < 150; ++y)
    for (int x = 0; x < 200; ++x) {
      if (!(mask_.at(x, y) > 0.5f)) continue;
      const Vec3 a(back.at(x, y, 0), back.at(x, y, 1), back.at(x, y, 2));
      const Vec3 b(normals_.at(x, y, 0), normals_.at(x, y, 1), normals_.at(x, y, 2));
      err += std::acos(std::clamp(a.dot(b), -1.0, 1.0));
      ++n;
    }
  EXPECT_LT(err / n * 180.0 / M_PI, 1.5);
}

TEST_F(SingleView, BadInputs) {
  EXPECT_THROW(EstimateSingleView(image_, Image(10, 10, 1), o_), std::invalid_argument);  // size mismatch
  EXPECT_THROW(EstimateSingleView(image_, Image(200, 150, 1), o_), std::invalid_argument);  // empty mask
  Image small(200, 150, 1);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) small.at(x, y) = 1.0f;
  EXPECT_THROW(EstimateSingleView(image_, small, o_), std::invalid_argument);  // under 500 px
  Image nan = image_;
  nan.at(120, 70, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(EstimateSingleView(nan, mask_, o_), std::invalid_argument);
  SingleViewOptions missing = o_;
  missing.model = (dir_ / "none.pt").string();
  EXPECT_THROW(EstimateSingleView(image_, mask_, missing), std::runtime_error);
  SingleViewOptions bad = o_;
  bad.work_size = 100;
  EXPECT_THROW(EstimateSingleView(image_, mask_, bad), std::invalid_argument);
}

}  // namespace
}  // namespace reflpose
