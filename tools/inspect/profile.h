// The profile command: a cross-section along a line. At samples every `step` metres
// from --from to --to: the undisturbed surface (before), the deformed surface (after
// = before + the change in height, bilinear between column centres as the engine
// answers queries), and the density of each layer of the column under the sample.
// Written as PREFIX.csv and a plot, PREFIX.png. Thread safety: none.
#pragma once

#include <string>
#include <vector>

#include "layers.h"
#include "soil_view.h"
#include "surface.h"

namespace vtim::inspect {

struct ProfileSample {
  double distance = 0;         // m from --from
  double x = 0, y = 0;         // world m
  double before = 0;           // undisturbed height, world z, m
  double after = 0;            // deformed height, world z, m
  double change = 0;           // after - before, m
  std::vector<float> density;  // kg/m^3, per layer, top first
  std::vector<float> initial;  // kg/m^3, the layers' initial density
};

struct Profile {
  std::vector<ProfileSample> samples;
  std::vector<double> layer_top, layer_bottom;  // initial depth of each layer, m
};

constexpr size_t kMaxProfileSamples = 100000;

// Samples from world (x0, y0) to (x1, y1); both ends inside the extent (OutOfRange
// naming --from or --to otherwise); step > 0.
Status SampleProfile(const SoilView& view, SurfaceSampler* surface, double x0, double y0, double x1, double y1,
                     double step, Profile* out);

// PREFIX.csv: one row per sample (distance_m, x_m, y_m, before_m, after_m, change_m,
// then density_<mid-depth>m and density_change_<mid-depth>m per layer, kg/m^3).
Status WriteProfileCsv(const std::string& path, const Profile& profile);
// PREFIX.png: surfaces before and after, the change, and the density change by depth.
Status WriteProfilePng(const std::string& path, const Profile& profile, const std::string& title, int* width,
                       int* height);

}  // namespace vtim::inspect
