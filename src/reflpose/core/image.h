// A plain float image, shared by every module (io reads and writes it).
#pragma once

#include <cstddef>
#include <vector>

namespace reflpose {

// A float image, row-major, interleaved channels: value(x, y, c) = data[(y*W + x)*C + c].
// Row 0 is the top row.
struct Image {
  int width = 0;            // [px]
  int height = 0;           // [px]
  int channels = 0;         // 1 (grey / mask), 3 (RGB) or 4 (RGBA)
  std::vector<float> data;  // width*height*channels values

  Image() = default;
  Image(int w, int h, int c, float fill = 0.0f)
      : width(w), height(h), channels(c), data(size_t(w) * h * c, fill) {}
  bool empty() const { return data.empty(); }
  float& at(int x, int y, int c = 0) { return data[(size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c = 0) const {
    return data[(size_t(y) * width + x) * channels + c];
  }
};

}  // namespace reflpose
