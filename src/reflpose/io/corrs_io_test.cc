#include "reflpose/io/corrs_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "reflpose/solver/synthetic.h"

namespace reflpose {
namespace {

TEST(CorrsIo, RoundTripIsExact) {
  SyntheticOptions o;
  o.num_pixel_normal = 25;
  o.num_reflection = 7;
  o.normal_noise_deg = 1.0;
  CorrespondenceFile f;
  f.corrs = GenerateSynthetic(o, 21).corrs;
  f.corrs.reflection_weight.assign(7, 0.5);
  f.principal_point = Vec2(128, 127.5);
  f.pixels_per_unit = 100.0;
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_rt.corrs.json").string();
  WriteCorrespondenceFile(f, path);
  const CorrespondenceFile g = ReadCorrespondenceFile(path);
  ASSERT_EQ(g.corrs.pixel_normal.size(), 25u);
  ASSERT_EQ(g.corrs.reflection.size(), 7u);
  for (size_t i = 0; i < 25; ++i) {
    EXPECT_EQ(g.corrs.pixel_normal[i].uv1, f.corrs.pixel_normal[i].uv1);
    EXPECT_EQ(g.corrs.pixel_normal[i].n2, f.corrs.pixel_normal[i].n2);
  }
  EXPECT_EQ(g.corrs.reflection[6].n1, f.corrs.reflection[6].n1);
  EXPECT_EQ(g.corrs.reflection_weight, f.corrs.reflection_weight);
  EXPECT_EQ(*g.principal_point, *f.principal_point);
  EXPECT_EQ(*g.pixels_per_unit, 100.0);
  std::filesystem::remove(path);
}

TEST(CorrsIo, OptionalDepthsRoundTrip) {
  SyntheticOptions o;
  o.num_pixel_normal = 12;
  o.num_reflection = 0;
  o.with_depth = true;
  CorrespondenceFile f;
  f.corrs = GenerateSynthetic(o, 3).corrs;
  f.corrs.pixel_normal[4].d2 = std::numeric_limits<double>::quiet_NaN();  // unknown: written as null
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_d.corrs.json").string();
  WriteCorrespondenceFile(f, path);
  const CorrespondenceFile g = ReadCorrespondenceFile(path);
  ASSERT_EQ(g.corrs.pixel_normal.size(), 12u);
  for (size_t i = 0; i < 12; ++i) {
    EXPECT_EQ(g.corrs.pixel_normal[i].HasDepth(), i != 4);
    if (i != 4) {
      EXPECT_EQ(g.corrs.pixel_normal[i].d1, f.corrs.pixel_normal[i].d1);
    }
  }
  // Rows without depth write no "pixel_normal_depth"; one of the wrong length is rejected.
  std::ofstream(path) << R"({"pixel_normal": [[1,2,3,4,0,0,-1,0,0,-1]], "pixel_normal_depth": [[1, 2], [3, 4]]})";
  EXPECT_THROW(ReadCorrespondenceFile(path), std::runtime_error);
  std::ofstream(path) << R"({"pixel_normal": [[1,2,3,4,0,0,-1,0,0,-1]], "pixel_normal_depth": [[1]]})";
  EXPECT_THROW(ReadCorrespondenceFile(path), std::runtime_error);
  std::filesystem::remove(path);
}

TEST(CorrsIo, WeightsOfWrongLengthRejected) {
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_w.corrs.json").string();
  std::ofstream(path) << R"({"pixel_normal": [[1,2,3,4,0,0,-1,0,0,-1]], "pixel_normal_weight": [1, 2]})";
  EXPECT_THROW(ReadCorrespondenceFile(path), std::runtime_error);
  std::filesystem::remove(path);
}

TEST(CorrsIo, StepOneModelRoundTripsAndBadOnesAreRejected) {
  SyntheticOptions o;
  o.num_pixel_normal = 10;
  o.num_reflection = 2;
  CorrespondenceFile f;
  f.corrs = GenerateSynthetic(o, 5).corrs;
  Step1Result s;
  s.ok = true;
  s.model.G21 << 0.9, 0.1, -0.2, 0.05, 1.1, 0.3, 0.2, -0.1, 0.8;
  s.model.angles = PhiTheta{0.3, -1.2};
  s.model.offset = 0.125;
  s.score = 7.5;
  s.inliers = {1, 0, 1, 1, 0, 1, 1, 0, 0, 1};
  f.step1 = s;
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_s1.corrs.json").string();
  WriteCorrespondenceFile(f, path);
  const CorrespondenceFile g = ReadCorrespondenceFile(path);
  ASSERT_TRUE(g.step1.has_value());
  EXPECT_TRUE(g.step1->ok);
  EXPECT_EQ(g.step1->model.G21, s.model.G21);
  EXPECT_EQ(g.step1->model.angles.phi, 0.3);
  EXPECT_EQ(g.step1->model.angles.theta, -1.2);
  EXPECT_EQ(g.step1->model.offset, 0.125);
  EXPECT_EQ(g.step1->score, 7.5);
  EXPECT_EQ(g.step1->inliers, s.inliers);
  EXPECT_EQ(g.step1->num_inliers, 6);
  // A file without "step1" reads back without one.
  f.step1.reset();
  WriteCorrespondenceFile(f, path);
  EXPECT_FALSE(ReadCorrespondenceFile(path).step1.has_value());
  const std::string rows = R"("pixel_normal": [[1,2,3,4,0,0,-1,0,0,-1],[1,2,3,4,0,0,-1,0,0,-1],[1,2,3,4,0,0,-1,0,0,-1],[1,2,3,4,0,0,-1,0,0,-1],[1,2,3,4,0,0,-1,0,0,-1]])";
  const std::string g21 = R"("G21": [[1,0,0],[0,1,0],[0,0,1]], "phi_rad": 0, "theta_rad": 0, "offset_px": 0)";
  for (const std::string& bad : {
           std::string(R"("step1": {)") + g21 + R"(, "inliers": [0, 1, 2, 5]})",     // row 5 does not exist
           std::string(R"("step1": {)") + g21 + R"(, "inliers": [0, 1, 2, 2]})",     // repeated
           std::string(R"("step1": {)") + g21 + R"(, "inliers": [0, 1, 2]})",        // fewer than 4
           std::string(R"("step1": {)") + g21 + R"(, "inliers": [0, 1, 2, 1.5]})",   // not an index
           std::string(R"("step1": {"G21": [[1,0,0],[0,1,0],[0,0,1]], "inliers": [0, 1, 2, 3]})"),  // no angles
           std::string(R"("step1": {"G21": [[1,0,0],[0,1,0],[0,0,0]], "phi_rad": 0, "theta_rad": 0, "offset_px": 0, "inliers": [0, 1, 2, 3]})"),
           std::string(R"("step1": [1, 2])")}) {
    std::ofstream(path) << "{" << rows << ", " << bad << "}";
    EXPECT_THROW(ReadCorrespondenceFile(path), std::runtime_error) << bad;
  }
  std::ofstream(path) << "{" << rows << R"(, "step1": {)" << g21 << R"(, "inliers": [0, 1, 2, 4]}})";
  EXPECT_EQ(ReadCorrespondenceFile(path).step1->num_inliers, 4);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace reflpose
