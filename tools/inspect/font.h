// A 5 x 7 pixel bitmap font of our own for the labels of vtim-inspect's images:
// digits, letters and the signs of numbers and units. Each glyph advances 6 pixels; a line is 8 pixels high. A
// character without a glyph is drawn as a small box. Pure functions over a pixel
// callback; thread-safe.
#pragma once

#include <functional>
#include <string>

namespace vtim::inspect {

constexpr int kGlyphWidth = 5, kGlyphHeight = 7, kGlyphAdvance = 6, kLineHeight = 8;

// Calls set(x, y) for every lit pixel of `text` with its top-left corner at (x, y),
// each font pixel `scale` x `scale` image pixels.
void DrawText(const std::string& text, int x, int y, int scale, const std::function<void(int, int)>& set);

// Width of `text` in image pixels (no trailing gap).
int TextWidth(const std::string& text, int scale = 1);

// True when the font has a glyph for c.
bool HasGlyph(char c);

}  // namespace vtim::inspect
