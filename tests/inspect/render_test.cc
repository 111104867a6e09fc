// The pieces of vtim-inspect's pictures on their own: the font, the tick steps and
// labels, the palettes' ends and the hillshade of known surfaces.
#include "render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

#include "font.h"

namespace vtim::inspect {
namespace {

std::vector<std::pair<int, int>> Pixels(const std::string& text) {
  std::vector<std::pair<int, int>> lit;
  DrawText(text, 0, 0, 1, [&](int x, int y) { lit.emplace_back(x, y); });
  return lit;
}

TEST(Font, EveryCharacterOfALabelHasItsOwnGlyph) {
  const std::string used = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ -+.,:/^[]()='_@%<>";
  std::set<std::vector<std::pair<int, int>>> shapes;
  for (char c : used) {
    EXPECT_TRUE(HasGlyph(c)) << c;
    const std::vector<std::pair<int, int>> lit = Pixels(std::string(1, c));
    for (const auto& [x, y] : lit) {
      EXPECT_TRUE(x >= 0 && x < kGlyphWidth && y >= 0 && y < kGlyphHeight) << c;
    }
    if (c != ' ') {
      EXPECT_FALSE(lit.empty()) << c;
    }
    shapes.insert(lit);
  }
  // 'l' and 'I', 'O' and '0' must differ too: no two glyphs alike.
  EXPECT_EQ(shapes.size(), used.size());
  EXPECT_FALSE(HasGlyph('~'));
  EXPECT_FALSE(Pixels("~").empty()) << "a missing glyph is drawn as a box";
  EXPECT_EQ(TextWidth("12"), kGlyphAdvance + kGlyphWidth);
  EXPECT_EQ(TextWidth("12", 2), 2 * (kGlyphAdvance + kGlyphWidth));
  EXPECT_EQ(TextWidth(""), 0);
}

TEST(Ticks, StepsAreOneTwoOrFiveTimesAPowerOfTen) {
  EXPECT_DOUBLE_EQ(TickStep(8, 5), 2);
  EXPECT_DOUBLE_EQ(TickStep(0.0191, 8), 0.002);
  EXPECT_DOUBLE_EQ(TickStep(1400, 7), 200);
  EXPECT_DOUBLE_EQ(TickStep(4, 6), 0.5);
  EXPECT_EQ(TickLabel(-0.004, 0.002), "-0.004");
  EXPECT_EQ(TickLabel(-1e-12, 0.002), "0.000") << "no minus zero";
  EXPECT_EQ(TickLabel(4380350, 0.5), "4380350.0");
  EXPECT_EQ(TickLabel(559766, 2), "559766");
}

TEST(Palettes, EndsAndMiddleAreTheDocumentedColours) {
  EXPECT_EQ(ColourOf(Palette::kDiverging, 0), kDivergingLow);
  EXPECT_EQ(ColourOf(Palette::kDiverging, 0.5), kNeutral);
  EXPECT_EQ(ColourOf(Palette::kDiverging, 1), kDivergingHigh);
  EXPECT_EQ(ColourOf(Palette::kSequential, 0), kNeutral);
  EXPECT_EQ(ColourOf(Palette::kSequential, 1), kSequentialHigh);
  EXPECT_EQ(ColourOf(Palette::kSequential, -3), kNeutral) << "clamped";
  EXPECT_EQ(ColourOf(Palette::kGrey, 1), (Rgb{255, 255, 255}));
}

TEST(Hillshade, AFlatSurfaceIsLitBySinAltitudeAndASlopeFacingTheSunIsBrighter) {
  Raster flat;
  flat.grid = RasterGrid{0, 0, 0.1, 5, 5};
  flat.values.assign(25, 100.0f);
  for (float v : Hillshade(flat, 1)) EXPECT_NEAR(v, std::sin(M_PI / 4), 1e-6);
  // Rising to the east, the slope faces west, toward the north-west sun: brighter;
  // falling to the east it faces away: darker.
  Raster east = flat, west = flat;
  for (int j = 0; j < 5; ++j) {
    for (int i = 0; i < 5; ++i) {
      east.values[size_t(j * 5 + i)] = float(0.05 * i);
      west.values[size_t(j * 5 + i)] = float(-0.05 * i);
    }
  }
  const float lit_flat = Hillshade(flat, 1)[12];
  EXPECT_GT(Hillshade(east, 1)[12], lit_flat);
  EXPECT_LT(Hillshade(west, 1)[12], lit_flat);
  EXPECT_NEAR(Hillshade(east, 1)[0], Hillshade(east, 1)[12], 1e-6) << "the edge sees the same slope";
  EXPECT_LT(Hillshade(west, 10)[12], Hillshade(west, 1)[12]) << "exaggerated";
}

}  // namespace
}  // namespace vtim::inspect
