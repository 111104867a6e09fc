#include "png_image.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vtim::lab {
namespace {

// A blue - teal - green - yellow ramp (close to viridis), t in [0, 1].
void ColourOf(float t, unsigned char rgb[3]) {
  static const float stops[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  t = std::clamp(t, 0.0f, 1.0f) * 4.0f;
  const int i = std::min(3, int(t));
  const float f = t - float(i);
  for (int c = 0; c < 3; ++c) rgb[c] = (unsigned char)(stops[i][c] + f * (stops[i + 1][c] - stops[i][c]));
}

}  // namespace

Status WriteFieldPng(const std::string& path, const FieldImage& f, float lo, float hi, int* png_width,
                     int* png_height) {
  if (f.width <= 0 || f.height <= 0 || f.values.size() != size_t(f.width) * size_t(f.height) || f.scale < 1) {
    return Status::InvalidArgument(path + ": empty or inconsistent field");
  }
  const int bar = 24, gap = 8;
  const int w = f.width * f.scale + gap + bar + 2, h = f.height * f.scale + 2;
  std::vector<unsigned char> pixels(size_t(w) * size_t(h) * 3, 255);
  auto put = [&](int x, int y, const unsigned char rgb[3]) {
    unsigned char* p = &pixels[(size_t(y) * size_t(w) + size_t(x)) * 3];
    p[0] = rgb[0];
    p[1] = rgb[1];
    p[2] = rgb[2];
  };
  const unsigned char black[3] = {0, 0, 0};
  const float span = hi > lo ? hi - lo : 1.0f;
  for (int j = 0; j < f.height; ++j) {
    for (int i = 0; i < f.width; ++i) {
      unsigned char rgb[3];
      ColourOf((f.values[size_t(j) * size_t(f.width) + size_t(i)] - lo) / span, rgb);
      const int top = 1 + (f.height - 1 - j) * f.scale;  // north up
      for (int y = 0; y < f.scale; ++y) {
        for (int x = 0; x < f.scale; ++x) put(1 + i * f.scale + x, top + y, rgb);
      }
    }
  }
  for (int x = 0; x < w - bar - gap; ++x) {
    put(x, 0, black);
    put(x, h - 1, black);
  }
  for (int y = 0; y < h; ++y) {
    put(0, y, black);
    put(w - bar - gap - 1, y, black);
  }
  for (int y = 1; y < h - 1; ++y) {  // the colour bar, hi at the top
    unsigned char rgb[3];
    ColourOf(1.0f - float(y - 1) / float(std::max(1, h - 3)), rgb);
    for (int x = w - bar; x < w; ++x) put(x, y, rgb);
  }
  FILE* file = std::fopen(path.c_str(), "wb");
  if (!file) return Status::IOError(path + ": cannot write");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(file);
    return Status::IOError(path + ": libpng failed");
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, png_uint_32(w), png_uint_32(h), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < h; ++y) png_write_row(png, &pixels[size_t(y) * size_t(w) * 3]);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(file) != 0) return Status::IOError(path + ": cannot write");
  if (png_width) *png_width = w;
  if (png_height) *png_height = h;
  return Status::Ok();
}

}  // namespace vtim::lab
