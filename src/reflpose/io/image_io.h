// Image files: OpenEXR (float/half RGB), Radiance .hdr (RGBE), 8-bit PNG (sRGB / masks).
// docs/CONVENTIONS.md "File formats": linear HDR as EXR or .hdr; 8-bit PNG is
// sRGB-encoded and linearised on load; masks are 8-bit PNG, object where > 127.
// Every reader throws std::runtime_error naming the file and what was wrong.
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/image.h"

namespace reflpose {

// The Image type itself lives in core/image.h (a plain value type every module uses).

// sRGB transfer function (IEC 61966-2-1), per component on [0, 1].
float SrgbToLinear(float v);
float LinearToSrgb(float v);

// OpenEXR. Reading accepts half, float or uint channels named R,G,B[,A] or Y (grey);
// the result has 3 channels (RGB; Y is replicated) or 4 if keep_alpha and A exists.
Image ReadExr(const std::string& path, bool keep_alpha = false);
// Writes 1, 3 or 4 channels (Y, RGB, RGBA) as FLOAT (or HALF if half_float), ZIP.
void WriteExr(const std::string& path, const Image& image, bool half_float = false);

// Radiance RGBE (.hdr/.pic): flat or new-style RLE scanlines, "-Y H +X W" orientation.
// Returns 3 channels of linear radiance.
Image ReadHdr(const std::string& path);
// Writes RGBE with RLE scanlines (used by tests and for compact HDR output).
void WriteHdr(const std::string& path, const Image& image);

// 8-bit PNG. linearize: decode sRGB to linear (colour images); otherwise values are
// v/255 (masks). Returns 1 channel for grey files, 3 for colour (alpha dropped).
Image ReadPng(const std::string& path, bool linearize = true);
// Writes 1 or 3 channels; values clamped to [0, 1]; srgb_encode applies the sRGB curve.
void WritePng(const std::string& path, const Image& image, bool srgb_encode = true);

// Reads a linear RGB image by extension: .exr, .hdr/.pic, .png/.jpg/.jpeg (linearised).
Image ReadImageLinear(const std::string& path);

// Mask from a PNG: 1 where the 8-bit value > 127, else 0 (1 channel). The value is the grey (or
// red) channel's, or the alpha's in an RGBA cut-out whose alpha is not one value everywhere.
// Throws std::runtime_error, saying so, on a PNG that holds only the values 0 and 1 (a boolean
// array saved as is).
Image ReadMask(const std::string& path);
// Writes a soft mask (coverage in [0,1], 1 channel) as 8-bit linear PNG.
void WriteMask(const std::string& path, const Image& mask);

}  // namespace reflpose
