// Pictures of rasters: an RGB image, colour maps, metric axes with tick labels and a
// colour scale bar (labels in the built-in font), hillshading, and PNG output
// through libpng. Display only; the values come from layers.h.
//
// Palettes (8-bit sRGB, linear between stops): kDiverging runs from blue
// (33, 102, 172) at the low end through the neutral (247, 247, 247) at the middle to
// red (178, 24, 43) at the high end; kSequential from the neutral (247, 247, 247) at
// the low end through yellow and orange to dark red (128, 0, 38); kGrey from black
// to white. Maps of signed values use kDiverging on [-a, a], a the largest |value|,
// so 0 is the neutral colour; maps of values >= 0 use kSequential on [0, max].
//
// Thread safety: pure functions; an Image is a value.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "layers.h"
#include "vtim/base/status.h"

namespace vtim::inspect {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
};

constexpr Rgb kNeutral{247, 247, 247};
constexpr Rgb kDivergingLow{33, 102, 172};
constexpr Rgb kDivergingHigh{178, 24, 43};
constexpr Rgb kSequentialHigh{128, 0, 38};

class Image {
 public:
  Image(int width, int height, Rgb fill = Rgb{255, 255, 255});
  int width() const { return width_; }
  int height() const { return height_; }
  void Set(int x, int y, Rgb c);  // ignores pixels outside
  Rgb At(int x, int y) const;
  void FillRect(int x0, int y0, int w, int h, Rgb c);
  void Line(int x0, int y0, int x1, int y1, Rgb c);
  void Text(const std::string& text, int x, int y, Rgb c = Rgb{0, 0, 0});
  const std::vector<uint8_t>& rgb() const { return rgb_; }

 private:
  int width_, height_;
  std::vector<uint8_t> rgb_;  // row-major, row 0 at the top
};

Status WritePng(const std::string& path, const Image& image);

enum class Palette { kDiverging, kSequential, kGrey };
Rgb ColourOf(Palette palette, double t);  // t in [0, 1], clamped

// A rectangle of the image and the data range it shows; y grows upward in data.
struct Frame {
  int x = 0, y = 0, w = 0, h = 0;  // image pixels, (x, y) the top-left corner
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  int PixelX(double v) const;
  int PixelY(double v) const;
};

// A black box around the frame with ticks at round values (1, 2 or 5 x 10^n) and
// their labels below and to the left, and the axis titles.
void DrawAxes(Image* image, const Frame& f, const std::string& x_title, const std::string& y_title);
// A vertical colour bar for [lo, hi] (hi at the top) with labelled ticks and a title.
void DrawColourBar(Image* image, int x, int y, int w, int h, Palette palette, double lo, double hi,
                   const std::string& title);

// The round tick step for about `count` ticks over `span`, and a label of v for it.
double TickStep(double span, int count);
std::string TickLabel(double v, double step);

// Illumination in [0, 1] of a height raster (m) from the north-west, 45 degrees up
// (Horn's slopes; edge pixels use their nearest neighbours), heights multiplied by
// z_factor first (> 1 shows ruts of millimetres on a 10 cm grid).
std::vector<float> Hillshade(const Raster& heights, double z_factor);

// The layout of a map picture: each raster pixel becomes scale x scale image pixels
// inside the frame at (left, top); margins hold the axes, the title and the bar.
struct MapLayout {
  int scale = 1;
  int left = 0, top = 0;      // the map area's top-left corner
  int width = 0, height = 0;  // the whole image
};
MapLayout LayoutMap(int nx, int ny);

struct MapPicture {
  std::string title;
  std::string unit;  // of the colour bar
  Palette palette = Palette::kDiverging;
  double lo = 0, hi = 1;  // the colour bar's range
};
// Draws the raster (its values mapped to lo..hi; kGrey draws values as they are in
// [0, 1]) with metric axes in world m and the colour bar.
Image RenderMap(const Raster& raster, const MapPicture& picture, MapLayout* layout);

}  // namespace vtim::inspect
