// A colour map of a 2-D field written as PNG (libpng): the field scaled up by a
// whole factor, a colour bar on the right, and a one-pixel frame. No text: the
// range and units go with the CSV written beside it.
#pragma once

#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim::lab {

struct FieldImage {
  int width = 0, height = 0;   // field cells; row 0 is the south row
  std::vector<float> values;   // width * height
  int scale = 4;               // pixels per cell
};

// Writes the field with a perceptual blue-to-yellow colour map from lo to hi.
// Returns the PNG's size in pixels through *png_width, *png_height.
Status WriteFieldPng(const std::string& path, const FieldImage& field, float lo, float hi, int* png_width = nullptr,
                     int* png_height = nullptr);

}  // namespace vtim::lab
