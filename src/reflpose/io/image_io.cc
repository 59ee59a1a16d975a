#include "reflpose/io/image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImathBox.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <sys/stat.h>
#include <unistd.h>
#include <fcntl.h>

namespace reflpose {
namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string Extension(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  const size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return Lower(path.substr(dot + 1));
}

void RequireReadable(const std::string& path, const char* what) {
  struct stat st;
  if (stat(path.c_str(), &st) != 0) {
    throw std::runtime_error(std::string("cannot read ") + what + " '" + path +
                             "': file does not exist (check the path)");
  }
  if (!S_ISREG(st.st_mode)) {
    throw std::runtime_error(std::string("cannot read ") + what + " '" + path +
                             "': not a regular file");
  }
}

void CheckWritable(const Image& image, const std::string& path) {
  if (image.width <= 0 || image.height <= 0 || image.empty() ||
      image.data.size() != size_t(image.width) * image.height * image.channels) {
    throw std::runtime_error("cannot write '" + path + "': image is empty or inconsistent");
  }
}

}  // namespace

float SrgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

float LinearToSrgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

// ---------------------------------------------------------------------------------------
// OpenEXR

Image ReadExr(const std::string& path, bool keep_alpha) {
  RequireReadable(path, "EXR image");
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    const Imf::ChannelList& ch = file.header().channels();
    const bool has_rgb = ch.findChannel("R") && ch.findChannel("G") && ch.findChannel("B");
    const bool has_y = ch.findChannel("Y") != nullptr;
    const bool has_a = ch.findChannel("A") != nullptr;
    if (!has_rgb && !has_y) {
      throw std::runtime_error("no R,G,B or Y channels");
    }
    const int c = (keep_alpha && has_a) ? 4 : 3;
    Image img(w, h, c);
    Imf::FrameBuffer fb;
    const size_t xs = sizeof(float) * c, ys = xs * w;
    // Base pointer shifted so that the data window origin lands on element 0.
    char* base = reinterpret_cast<char*>(img.data.data()) -
                 (ptrdiff_t(dw.min.x) * ptrdiff_t(xs) + ptrdiff_t(dw.min.y) * ptrdiff_t(ys));
    const char* names[3] = {"R", "G", "B"};
    for (int k = 0; k < 3; ++k) {
      const char* name = has_rgb ? names[k] : "Y";
      fb.insert(name, Imf::Slice(Imf::FLOAT, base + k * sizeof(float), xs, ys, 1, 1, 0.0));
      if (!has_rgb) break;  // Y: fill channel 0 and replicate below
    }
    if (c == 4) fb.insert("A", Imf::Slice(Imf::FLOAT, base + 3 * sizeof(float), xs, ys, 1, 1, 1.0));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    if (!has_rgb) {
      for (size_t i = 0; i < size_t(w) * h; ++i) {
        img.data[i * c + 1] = img.data[i * c + 2] = img.data[i * c];
      }
    }
    return img;
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot read EXR image '" + path + "': " + e.what());
  }
}

void WriteExr(const std::string& path, const Image& image, bool half_float) {
  CheckWritable(image, path);
  const int c = image.channels;
  if (c != 1 && c != 3 && c != 4) {
    throw std::runtime_error("cannot write EXR '" + path + "': need 1, 3 or 4 channels");
  }
  try {
    const Imf::PixelType type = half_float ? Imf::HALF : Imf::FLOAT;
    Imf::Header header(image.width, image.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    const char* rgba[4] = {"R", "G", "B", "A"};
    const int nch = c;
    for (int k = 0; k < nch; ++k) header.channels().insert(c == 1 ? "Y" : rgba[k], Imf::Channel(type));
    // Half output needs half buffers; convert once.
    std::vector<half> halves;
    Imf::FrameBuffer fb;
    if (half_float) {
      halves.resize(image.data.size());
      for (size_t i = 0; i < halves.size(); ++i) halves[i] = half(image.data[i]);
      const size_t xs = sizeof(half) * c, ys = xs * image.width;
      char* base = reinterpret_cast<char*>(halves.data());
      for (int k = 0; k < nch; ++k)
        fb.insert(c == 1 ? "Y" : rgba[k], Imf::Slice(Imf::HALF, base + k * sizeof(half), xs, ys));
    } else {
      const size_t xs = sizeof(float) * c, ys = xs * image.width;
      char* base = const_cast<char*>(reinterpret_cast<const char*>(image.data.data()));
      for (int k = 0; k < nch; ++k)
        fb.insert(c == 1 ? "Y" : rgba[k], Imf::Slice(Imf::FLOAT, base + k * sizeof(float), xs, ys));
    }
    Imf::OutputFile file(path.c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(image.height);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot write EXR image '" + path + "': " + e.what());
  }
}

// ---------------------------------------------------------------------------------------
// Radiance RGBE

namespace {

void RgbeToFloat(const unsigned char* rgbe, float* out) {
  if (rgbe[3] == 0) {
    out[0] = out[1] = out[2] = 0.0f;
    return;
  }
  const float f = std::ldexp(1.0f, int(rgbe[3]) - (128 + 8));
  for (int k = 0; k < 3; ++k) out[k] = (rgbe[k] + 0.5f) * f;
}

void FloatToRgbe(const float* in, unsigned char* rgbe) {
  const float m = std::max({in[0], in[1], in[2]});
  if (!(m > 1e-32f)) {
    rgbe[0] = rgbe[1] = rgbe[2] = rgbe[3] = 0;
    return;
  }
  int e;
  const float f = std::frexp(m, &e) * 256.0f / m;
  for (int k = 0; k < 3; ++k) rgbe[k] = (unsigned char)std::clamp(std::max(in[k], 0.0f) * f, 0.0f, 255.0f);
  rgbe[3] = (unsigned char)(e + 128);
}

}  // namespace

Image ReadHdr(const std::string& path) {
  RequireReadable(path, "Radiance HDR image");
  std::ifstream in(path, std::ios::binary);
  auto fail = [&](const std::string& why) -> std::runtime_error {
    return std::runtime_error("cannot read Radiance HDR image '" + path + "': " + why);
  };
  std::string line;
  if (!std::getline(in, line) || line.rfind("#?", 0) != 0) throw fail("missing '#?' signature");
  bool format_ok = true;
  while (std::getline(in, line) && !line.empty()) {
    if (line.rfind("FORMAT=", 0) == 0 && line != "FORMAT=32-bit_rle_rgbe") format_ok = false;
  }
  if (!format_ok) throw fail("unsupported FORMAT (only 32-bit_rle_rgbe)");
  if (!std::getline(in, line)) throw fail("missing resolution line");
  int w = 0, h = 0;
  char ys[3] = {0}, xs[3] = {0};
  if (std::sscanf(line.c_str(), "%2s %d %2s %d", ys, &h, xs, &w) != 4 ||
      std::string(ys) != "-Y" || std::string(xs) != "+X" || w <= 0 || h <= 0) {
    throw fail("unsupported resolution line '" + line + "' (need '-Y H +X W')");
  }
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t pos = 0;
  Image img(w, h, 3);
  std::vector<unsigned char> scan(size_t(w) * 4);
  for (int y = 0; y < h; ++y) {
    if (pos + 4 > bytes.size()) throw fail("truncated pixel data");
    const unsigned char* p = &bytes[pos];
    const bool rle = w >= 8 && w < 32768 && p[0] == 2 && p[1] == 2 && ((p[2] << 8) | p[3]) == w &&
                     !(p[2] & 0x80);
    if (rle) {
      pos += 4;
      for (int k = 0; k < 4; ++k) {
        int x = 0;
        while (x < w) {
          if (pos >= bytes.size()) throw fail("truncated RLE data");
          int count = bytes[pos++];
          if (count > 128) {
            count -= 128;
            if (x + count > w || pos >= bytes.size()) throw fail("bad RLE run");
            const unsigned char v = bytes[pos++];
            for (int i = 0; i < count; ++i) scan[size_t(x++) * 4 + k] = v;
          } else {
            if (count == 0 || x + count > w || pos + count > bytes.size()) throw fail("bad RLE dump");
            for (int i = 0; i < count; ++i) scan[size_t(x++) * 4 + k] = bytes[pos++];
          }
        }
      }
    } else {  // flat (no old-style RLE support: rare in practice)
      if (pos + size_t(w) * 4 > bytes.size()) throw fail("truncated flat scanline");
      std::memcpy(scan.data(), &bytes[pos], size_t(w) * 4);
      pos += size_t(w) * 4;
    }
    for (int x = 0; x < w; ++x) RgbeToFloat(&scan[size_t(x) * 4], &img.data[(size_t(y) * w + x) * 3]);
  }
  return img;
}

void WriteHdr(const std::string& path, const Image& image) {
  CheckWritable(image, path);
  if (image.channels < 3) throw std::runtime_error("cannot write HDR '" + path + "': need RGB");
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write HDR image '" + path + "': cannot open file");
  out << "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y " << image.height << " +X " << image.width << "\n";
  const int w = image.width;
  std::vector<unsigned char> scan(size_t(w) * 4);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < w; ++x) FloatToRgbe(&image.data[(size_t(y) * w + x) * image.channels], &scan[size_t(x) * 4]);
    if (w < 8 || w >= 32768) {
      out.write(reinterpret_cast<const char*>(scan.data()), scan.size());
      continue;
    }
    const unsigned char head[4] = {2, 2, (unsigned char)(w >> 8), (unsigned char)(w & 255)};
    out.write(reinterpret_cast<const char*>(head), 4);
    for (int k = 0; k < 4; ++k) {  // simple RLE: runs >= 3 as runs, else literal dumps
      int x = 0;
      while (x < w) {
        int run = 1;
        while (x + run < w && run < 127 && scan[size_t(x + run) * 4 + k] == scan[size_t(x) * 4 + k]) ++run;
        if (run >= 3) {
          const unsigned char b[2] = {(unsigned char)(128 + run), scan[size_t(x) * 4 + k]};
          out.write(reinterpret_cast<const char*>(b), 2);
          x += run;
        } else {
          int n = 0;
          while (x + n < w && n < 128) {
            if (x + n + 2 < w && scan[size_t(x + n) * 4 + k] == scan[size_t(x + n + 1) * 4 + k] &&
                scan[size_t(x + n) * 4 + k] == scan[size_t(x + n + 2) * 4 + k])
              break;
            ++n;
          }
          if (n == 0) n = 1;
          const unsigned char c = (unsigned char)n;
          out.write(reinterpret_cast<const char*>(&c), 1);
          for (int i = 0; i < n; ++i) out.put(char(scan[size_t(x + i) * 4 + k]));
          x += n;
        }
      }
    }
  }
  if (!out) throw std::runtime_error("cannot write HDR image '" + path + "': write failed");
}

// ---------------------------------------------------------------------------------------
// PNG (OpenCV codecs; BGR order inside OpenCV)

// libpng and libjpeg print their own message to stderr before OpenCV returns an empty image
// for a truncated or corrupt file; the caller's one-line error says the same, so stderr is
// pointed at /dev/null for the decoding call (files are read before any worker thread starts).
class QuietStderr {
 public:
  QuietStderr() {
    std::fflush(stderr);
    saved_ = dup(2);
    const int nul = open("/dev/null", O_WRONLY);
    if (saved_ >= 0 && nul >= 0) dup2(nul, 2);
    if (nul >= 0) close(nul);
  }
  ~QuietStderr() {
    std::fflush(stderr);
    if (saved_ >= 0) {
      dup2(saved_, 2);
      close(saved_);
    }
  }
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  int saved_ = -1;
};

// The file decoded as stored (8 or 16 bit, 1-4 channels in OpenCV's BGR(A) order).
static cv::Mat DecodePng(const std::string& path) {
  RequireReadable(path, "PNG/JPEG image");
  cv::Mat m;
  {
    const QuietStderr quiet;
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  }
  if (m.empty()) throw std::runtime_error("cannot read image '" + path + "': not a decodable PNG/JPEG");
  if (m.depth() != CV_8U && m.depth() != CV_16U) {
    throw std::runtime_error("cannot read image '" + path + "': only 8/16-bit PNG/JPEG supported");
  }
  return m;
}

Image ReadPng(const std::string& path, bool linearize) {
  const cv::Mat m = DecodePng(path);
  const double scale = m.depth() == CV_16U ? 1.0 / 65535.0 : 1.0 / 255.0;
  const int src_c = m.channels();
  const int c = src_c == 1 ? 1 : 3;
  Image img(m.cols, m.rows, c);
  // sRGB LUT for 8-bit; direct formula for 16-bit.
  float lut[256];
  for (int i = 0; i < 256; ++i) lut[i] = linearize ? SrgbToLinear(i / 255.0f) : i / 255.0f;
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) {
      for (int k = 0; k < c; ++k) {
        const int src_k = c == 1 ? 0 : 2 - k;  // BGR(A) -> RGB
        float v;
        if (m.depth() == CV_8U) {
          v = lut[m.ptr<unsigned char>(y)[x * src_c + src_k]];
        } else {
          v = float(m.ptr<unsigned short>(y)[x * src_c + src_k] * scale);
          if (linearize) v = SrgbToLinear(v);
        }
        img.at(x, y, k) = v;
      }
    }
  }
  return img;
}

void WritePng(const std::string& path, const Image& image, bool srgb_encode) {
  CheckWritable(image, path);
  const int c = image.channels;
  if (c != 1 && c != 3) throw std::runtime_error("cannot write PNG '" + path + "': need 1 or 3 channels");
  cv::Mat m(image.height, image.width, c == 1 ? CV_8UC1 : CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      for (int k = 0; k < c; ++k) {
        float v = std::clamp(image.at(x, y, k), 0.0f, 1.0f);
        if (srgb_encode) v = LinearToSrgb(v);
        m.ptr<unsigned char>(y)[x * c + (c == 1 ? 0 : 2 - k)] = (unsigned char)std::lround(v * 255.0f);
      }
    }
  }
  bool ok = false;
  try {
    ok = cv::imwrite(path, m);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot write PNG '" + path + "': " + e.what());
  }
  if (!ok) throw std::runtime_error("cannot write PNG '" + path + "': encoder failed (check the directory)");
}

Image ReadImageLinear(const std::string& path) {
  const std::string ext = Extension(path);
  if (ext == "exr") return ReadExr(path);
  if (ext == "hdr" || ext == "pic") return ReadHdr(path);
  if (ext == "png" || ext == "jpg" || ext == "jpeg") {
    Image img = ReadPng(path, true);
    if (img.channels == 1) {  // grey -> RGB
      Image rgb(img.width, img.height, 3);
      for (size_t i = 0; i < size_t(img.width) * img.height; ++i)
        rgb.data[i * 3] = rgb.data[i * 3 + 1] = rgb.data[i * 3 + 2] = img.data[i];
      return rgb;
    }
    return img;
  }
  throw std::runtime_error("cannot read image '" + path +
                           "': unknown extension (use .exr, .hdr, .png or .jpg)");
}

Image ReadMask(const std::string& path) {
  const cv::Mat m = DecodePng(path);
  const int src_c = m.channels();
  const float full = m.depth() == CV_16U ? 65535.0f : 255.0f;
  auto value = [&](int x, int y, int k) {
    return (m.depth() == CV_8U ? m.ptr<unsigned char>(y)[x * src_c + k] : m.ptr<unsigned short>(y)[x * src_c + k]) / full;
  };
  // The channel that holds the mask: grey, else red; but a cut-out (RGBA whose alpha is not one
  // value everywhere) holds its object in the alpha, whatever its colours are.
  int k = src_c == 1 ? 0 : 2;
  if (src_c == 4) {
    float lo = 1.0f, hi = 0.0f;
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) lo = std::min(lo, value(x, y, 3)), hi = std::max(hi, value(x, y, 3));
    if (hi > lo) k = 3;
  }
  // A boolean array saved as is (values 0 and 1 only) would read as an empty mask under the > 127
  // rule of docs/CONVENTIONS.md; say so instead of "0 object pixels".
  float top = 0.0f;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) top = std::max(top, value(x, y, k));
  if (top > 0.0f && top * 255.0f < 1.5f) {
    throw std::runtime_error("mask '" + path + "' holds only the values 0 and 1; object pixels must be above 127 (save it as 0 / 255)");
  }
  Image out(m.cols, m.rows, 1);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) out.at(x, y) = value(x, y, k) * 255.0f > 127.5f ? 1.0f : 0.0f;
  return out;
}

void WriteMask(const std::string& path, const Image& mask) {
  if (mask.channels != 1) throw std::runtime_error("cannot write mask '" + path + "': need 1 channel");
  WritePng(path, mask, false);
}

}  // namespace reflpose
