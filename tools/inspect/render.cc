#include "render.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "font.h"

namespace vtim::inspect {
namespace {

constexpr Rgb kBlack{0, 0, 0};

// Map margins, image pixels: tick labels and the axis title below and to the left,
// the title above, the colour bar and its labels to the right.
constexpr int kMapLeft = 72, kMapTop = 26, kMapBottom = 44;
constexpr int kBarGap = 14, kBarWidth = 16, kMapRight = kBarGap + kBarWidth + 74;
constexpr int kMapTarget = 512;  // the map area's longer side, at most, when it is enlarged
constexpr int kMaxScale = 8;

Rgb Mix(const Rgb stops[], int count, double t) {
  t = std::clamp(std::isfinite(t) ? t : 0.5, 0.0, 1.0) * (count - 1);
  const int i = std::min(count - 2, int(t));
  const double f = t - i;
  auto lerp = [f](uint8_t a, uint8_t b) { return uint8_t(std::lround(a + f * (double(b) - double(a)))); };
  return Rgb{lerp(stops[i].r, stops[i + 1].r), lerp(stops[i].g, stops[i + 1].g), lerp(stops[i].b, stops[i + 1].b)};
}

}  // namespace

Image::Image(int width, int height, Rgb fill)
    : width_(width), height_(height), rgb_(size_t(width) * size_t(height) * 3) {
  for (size_t p = 0; p < rgb_.size(); p += 3) {
    rgb_[p] = fill.r;
    rgb_[p + 1] = fill.g;
    rgb_[p + 2] = fill.b;
  }
}

void Image::Set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return;
  uint8_t* p = &rgb_[(size_t(y) * size_t(width_) + size_t(x)) * 3];
  p[0] = c.r;
  p[1] = c.g;
  p[2] = c.b;
}

Rgb Image::At(int x, int y) const {
  const uint8_t* p = &rgb_[(size_t(y) * size_t(width_) + size_t(x)) * 3];
  return Rgb{p[0], p[1], p[2]};
}

void Image::FillRect(int x0, int y0, int w, int h, Rgb c) {
  for (int y = y0; y < y0 + h; ++y) {
    for (int x = x0; x < x0 + w; ++x) Set(x, y, c);
  }
}

void Image::Line(int x0, int y0, int x1, int y1, Rgb c) {  // Bresenham
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0), sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  while (true) {
    Set(x0, y0, c);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
}

void Image::Text(const std::string& text, int x, int y, Rgb c) {
  DrawText(text, x, y, 1, [&](int px, int py) { Set(px, py, c); });
}

Status WritePng(const std::string& path, const Image& image) {
  FILE* file = std::fopen(path.c_str(), "wb");
  if (!file) return Status::IOError("--out " + path + ": cannot write the file");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(file);
    return Status::IOError("--out " + path + ": libpng failed");
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, png_uint_32(image.width()), png_uint_32(image.height()), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < image.height(); ++y) {
    png_write_row(png, &image.rgb()[size_t(y) * size_t(image.width()) * 3]);
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(file) != 0) return Status::IOError("--out " + path + ": cannot write the file");
  return Status::Ok();
}

Rgb ColourOf(Palette palette, double t) {
  static const Rgb diverging[] = {kDivergingLow, {103, 169, 207}, kNeutral, {239, 138, 98}, kDivergingHigh};
  static const Rgb sequential[] = {kNeutral, {254, 217, 118}, {253, 141, 60}, {227, 26, 28}, kSequentialHigh};
  static const Rgb grey[] = {{0, 0, 0}, {255, 255, 255}};
  switch (palette) {
    case Palette::kDiverging:
      return Mix(diverging, 5, t);
    case Palette::kSequential:
      return Mix(sequential, 5, t);
    case Palette::kGrey:
      return Mix(grey, 2, t);
  }
  return kNeutral;
}

// The pixel whose span holds v: [x0, x1] is cut into w equal spans.
int Frame::PixelX(double v) const { return x + std::clamp(int(std::floor((v - x0) / (x1 - x0) * w)), 0, w - 1); }
int Frame::PixelY(double v) const {
  return y + h - 1 - std::clamp(int(std::floor((v - y0) / (y1 - y0) * h)), 0, h - 1);
}

double TickStep(double span, int count) {
  if (!(span > 0) || !std::isfinite(span)) return 1;
  const double raw = span / count, mag = std::pow(10.0, std::floor(std::log10(raw))), f = raw / mag;
  return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
}

std::string TickLabel(double v, double step) {
  char text[48];
  const int decimals = std::max(0, int(std::ceil(-std::log10(step) - 1e-9)));
  if (std::fabs(v) < step * 1e-6) v = 0;  // no "-0.000"
  if (decimals > 6 || std::fabs(v) >= 1e9) {
    std::snprintf(text, sizeof(text), "%.2g", v);
  } else {
    std::snprintf(text, sizeof(text), "%.*f", decimals, v);
  }
  return text;
}

void DrawAxes(Image* image, const Frame& f, const std::string& x_title, const std::string& y_title) {
  for (int x = f.x - 1; x <= f.x + f.w; ++x) {
    image->Set(x, f.y - 1, kBlack);
    image->Set(x, f.y + f.h, kBlack);
  }
  for (int y = f.y - 1; y <= f.y + f.h; ++y) {
    image->Set(f.x - 1, y, kBlack);
    image->Set(f.x + f.w, y, kBlack);
  }
  const double sx = TickStep(f.x1 - f.x0, std::max(2, f.w / 90));
  for (double v = std::ceil(f.x0 / sx - 1e-9) * sx; v <= f.x1 + 1e-9 * sx; v += sx) {
    const int px = f.PixelX(v);
    for (int k = 1; k <= 4; ++k) image->Set(px, f.y + f.h + k, kBlack);
    const std::string label = TickLabel(v, sx);
    image->Text(label, px - TextWidth(label) / 2, f.y + f.h + 7);
  }
  const double sy = TickStep(f.y1 - f.y0, std::max(2, f.h / 60));
  for (double v = std::ceil(f.y0 / sy - 1e-9) * sy; v <= f.y1 + 1e-9 * sy; v += sy) {
    const int py = f.PixelY(v);
    for (int k = 1; k <= 4; ++k) image->Set(f.x - 1 - k, py, kBlack);
    const std::string label = TickLabel(v, sy);
    image->Text(label, f.x - 7 - TextWidth(label), py - kGlyphHeight / 2);
  }
  image->Text(x_title, f.x + (f.w - TextWidth(x_title)) / 2, f.y + f.h + 7 + kLineHeight + 4);
  image->Text(y_title, std::max(2, f.x - 7 - TextWidth(y_title)), f.y - kLineHeight - 3);
}

void DrawColourBar(Image* image, int x, int y, int w, int h, Palette palette, double lo, double hi,
                   const std::string& title) {
  for (int r = 0; r < h; ++r) {
    const Rgb c = ColourOf(palette, h > 1 ? 1.0 - double(r) / double(h - 1) : 0.5);
    for (int k = 0; k < w; ++k) image->Set(x + k, y + r, c);
  }
  Frame f{x, y, w, h, 0, 1, lo, hi > lo ? hi : lo + 1};
  for (int k = -1; k <= w; ++k) {
    image->Set(x + k, y - 1, kBlack);
    image->Set(x + k, y + h, kBlack);
  }
  for (int r = -1; r <= h; ++r) {
    image->Set(x - 1, y + r, kBlack);
    image->Set(x + w, y + r, kBlack);
  }
  const double step = TickStep(f.y1 - f.y0, std::max(3, h / 45));
  for (double v = std::ceil(f.y0 / step - 1e-9) * step; v <= f.y1 + 1e-9 * step; v += step) {
    const int py = f.PixelY(v);
    for (int k = 1; k <= 3; ++k) image->Set(x + w + k, py, kBlack);
    image->Text(TickLabel(v, step), x + w + 6, py - kGlyphHeight / 2);
  }
  image->Text(title, x - 4, y - kLineHeight - 3);
}

std::vector<float> Hillshade(const Raster& heights, double z_factor) {
  const RasterGrid& g = heights.grid;
  std::vector<float> out(heights.values.size(), 0.0f);
  const double azimuth = 315.0 * M_PI / 180.0, altitude = 45.0 * M_PI / 180.0;
  const double zenith = M_PI / 2 - altitude;
  auto z = [&](int i, int j) {
    return z_factor * double(heights.At(std::clamp(i, 0, g.nx - 1), std::clamp(j, 0, g.ny - 1)));
  };
  for (int32_t j = 0; j < g.ny; ++j) {
    for (int32_t i = 0; i < g.nx; ++i) {
      // Horn (1981): slopes from the 3 x 3 neighbourhood, j growing north; on the
      // raster's edge the difference spans one pixel instead of two.
      const int span_x = std::min(i + 1, g.nx - 1) - std::max(i - 1, 0);
      const int span_y = std::min(j + 1, g.ny - 1) - std::max(j - 1, 0);
      const double dzdx = span_x == 0 ? 0.0
                                      : ((z(i + 1, j + 1) + 2 * z(i + 1, j) + z(i + 1, j - 1)) -
                                         (z(i - 1, j + 1) + 2 * z(i - 1, j) + z(i - 1, j - 1))) /
                                            (4 * span_x * g.px);
      const double dzdy = span_y == 0 ? 0.0
                                      : ((z(i - 1, j + 1) + 2 * z(i, j + 1) + z(i + 1, j + 1)) -
                                         (z(i - 1, j - 1) + 2 * z(i, j - 1) + z(i + 1, j - 1))) /
                                            (4 * span_y * g.px);
      const double slope = std::atan(std::hypot(dzdx, dzdy));
      // Aspect as a compass direction of the downhill side; light from the azimuth.
      const double aspect = std::atan2(-dzdx, -dzdy);
      const double shade =
          std::cos(zenith) * std::cos(slope) + std::sin(zenith) * std::sin(slope) * std::cos(azimuth - aspect);
      out[size_t(j) * size_t(g.nx) + size_t(i)] = float(std::clamp(shade, 0.0, 1.0));
    }
  }
  return out;
}

MapLayout LayoutMap(int nx, int ny) {
  MapLayout l;
  l.scale = std::clamp(kMapTarget / std::max(nx, ny), 1, kMaxScale);
  l.left = kMapLeft;
  l.top = kMapTop;
  l.width = kMapLeft + nx * l.scale + kMapRight;
  l.height = kMapTop + ny * l.scale + kMapBottom;
  return l;
}

Image RenderMap(const Raster& raster, const MapPicture& picture, MapLayout* layout) {
  const RasterGrid& g = raster.grid;
  *layout = LayoutMap(g.nx, g.ny);
  const int k = layout->scale;
  Image image(layout->width, layout->height);
  const double span = picture.hi > picture.lo ? picture.hi - picture.lo : 1.0;
  for (int32_t j = 0; j < g.ny; ++j) {
    for (int32_t i = 0; i < g.nx; ++i) {
      const double v = raster.At(i, j);
      const Rgb c = ColourOf(picture.palette, picture.palette == Palette::kGrey ? v : (v - picture.lo) / span);
      image.FillRect(layout->left + i * k, layout->top + (g.ny - 1 - j) * k, k, k, c);  // north up
    }
  }
  const Frame f{layout->left, layout->top, g.nx * k, g.ny * k, g.x0, g.x0 + g.nx * g.px, g.y0, g.y0 + g.ny * g.px};
  DrawAxes(&image, f, "x [m]", "y [m]");
  image.Text(picture.title, layout->left, 4);
  DrawColourBar(&image, f.x + f.w + kBarGap, f.y, kBarWidth, f.h, picture.palette, picture.lo, picture.hi,
                picture.unit);
  return image;
}

}  // namespace vtim::inspect
