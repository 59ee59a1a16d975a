#include "reflpose/io/corrs_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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

TEST(CorrsIo, WeightsOfWrongLengthRejected) {
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_w.corrs.json").string();
  std::ofstream(path) << R"({"pixel_normal": [[1,2,3,4,0,0,-1,0,0,-1]], "pixel_normal_weight": [1, 2]})";
  EXPECT_THROW(ReadCorrespondenceFile(path), std::runtime_error);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace reflpose
