// The built-in demo terrain: 400 m x 300 m of rolling hills on a 0.5 m grid, NURBS
// bumps and a washboard patch, two soil classes (CL west, SM east of a wavy line)
// and an RCI gradient from 40 (west) to 160 (east). Made from formulas, no files.
#pragma once

#include <string>

#include "vtim/db/store.h"

namespace vtim::tools {

constexpr const char* kDemoTerrainName = "demo";
constexpr double kDemoSoilSpacing = 0.1;  // m between soil columns
constexpr int kDemoLayers = 12;
constexpr double kDemoLayer = 0.05;       // m

// The demo's base height (world z, m) at local (x, y); tests compare against it.
double DemoBaseHeight(double x, double y);

// Writes the demo terrain named `name` into the store (one transaction).
Status BuildDemoTerrain(Store* store, const std::string& name, std::string* report);

// A bicubic bump patch over [x0, x0 + size] x [y0, y0 + size] (local), `height` at its
// centre, zero with zero slope along its border.
NurbsPatch MakeBumpPatch(float x0, float y0, float size, float height);

}  // namespace vtim::tools
