#include "profile.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "render.h"

namespace vtim::inspect {
namespace {

std::string Mid(double top, double bottom) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.4g", 0.5 * (top + bottom));
  return text;
}

}  // namespace

Status SampleProfile(const SoilView& view, SurfaceSampler* surface, double x0, double y0, double x1, double y1,
                     double step, Profile* out) {
  const TerrainGrid& g = view.terrain().grid;
  auto inside = [&](double x, double y) { return g.ContainsLocal(x - g.origin_x, y - g.origin_y); };
  std::ostringstream at;
  at.precision(12);
  if (!inside(x0, y0)) {
    at << "--from " << x0 << "," << y0;
  } else if (!inside(x1, y1)) {
    at << "--to " << x1 << "," << y1;
  }
  if (!at.str().empty()) {
    return Status::OutOfRange(at.str() + " lies outside terrain '" + view.terrain().name + "', whose extent is " +
                              view.ExtentText());
  }
  const double length = std::hypot(x1 - x0, y1 - y0);
  if (!(length > 0)) return Status::InvalidArgument("--from and --to are the same point");
  const double count = std::floor(length / step + 1e-9) + 1;
  if (count > double(kMaxProfileSamples)) {
    return Status::InvalidArgument("--step " + std::to_string(step) + " m gives " + std::to_string(int64_t(count)) +
                                   " samples over " + std::to_string(length) + " m; at most " +
                                   std::to_string(kMaxProfileSamples));
  }
  out->layer_top.clear();
  out->layer_bottom.clear();
  double top = 0;
  for (double h : view.terrain().layer_thickness) {
    out->layer_top.push_back(top);
    out->layer_bottom.push_back(top += h);
  }
  ChangeWindow change;
  VTIM_RETURN_IF_ERROR(ReadChangeWindow(view, std::min(x0, x1) - g.origin_x, std::min(y0, y1) - g.origin_y,
                                        std::max(x0, x1) - g.origin_x, std::max(y0, y1) - g.origin_y, &change));
  ColumnReader columns(view, surface);
  out->samples.clear();
  for (int64_t k = 0; k < int64_t(count); ++k) {
    ProfileSample p;
    p.distance = std::min(length, k * step);
    p.x = x0 + (x1 - x0) * p.distance / length;
    p.y = y0 + (y1 - y0) * p.distance / length;
    const double lx = p.x - g.origin_x, ly = p.y - g.origin_y;
    StatusOr<double> before = surface->Undisturbed(lx, ly);
    if (!before.ok()) return before.status();
    p.before = *before;
    p.change = change.At(lx, ly);
    p.after = p.before + p.change;
    VTIM_RETURN_IF_ERROR(columns.Density(ColumnOf(lx, view.spacing(), view.columns_x()),
                                         ColumnOf(ly, view.spacing(), view.columns_y()), &p.density, &p.initial));
    out->samples.push_back(std::move(p));
  }
  return Status::Ok();
}

Status WriteProfileCsv(const std::string& path, const Profile& profile) {
  std::ofstream f(path);
  if (!f) return Status::IOError("--out " + path + ": cannot write the file");
  f << "distance_m,x_m,y_m,before_m,after_m,change_m";
  for (size_t k = 0; k < profile.layer_top.size(); ++k)
    f << ",density_" << Mid(profile.layer_top[k], profile.layer_bottom[k]) << "m";
  for (size_t k = 0; k < profile.layer_top.size(); ++k) {
    f << ",density_change_" << Mid(profile.layer_top[k], profile.layer_bottom[k]) << "m";
  }
  f << "\n";
  char text[64];
  for (const ProfileSample& p : profile.samples) {
    std::snprintf(text, sizeof(text), "%.4f,%.4f,%.4f", p.distance, p.x, p.y);
    f << text;
    std::snprintf(text, sizeof(text), ",%.6f,%.6f,%.9f", p.before, p.after, p.change);
    f << text;
    for (float d : p.density) {
      std::snprintf(text, sizeof(text), ",%.3f", d);
      f << text;
    }
    for (size_t k = 0; k < p.density.size(); ++k) {
      std::snprintf(text, sizeof(text), ",%.3f", double(p.density[k]) - double(p.initial[k]));
      f << text;
    }
    f << "\n";
  }
  f.close();
  if (!f) return Status::IOError("--out " + path + ": cannot write the file");
  return Status::Ok();
}

Status WriteProfilePng(const std::string& path, const Profile& profile, const std::string& title, int* width,
                       int* height) {
  constexpr Rgb kBefore{120, 120, 120}, kAfter{178, 24, 43};
  const std::vector<ProfileSample>& s = profile.samples;
  const int left = 72, plot_w = 600;
  Image image(left + plot_w + 110, 560);
  image.Text(title, left, 4);
  const double d1 = s.back().distance > 0 ? s.back().distance : 1;
  auto polyline = [&](const Frame& f, auto value, Rgb c) {
    for (size_t k = 1; k < s.size(); ++k) {
      image.Line(f.PixelX(s[k - 1].distance), f.PixelY(value(s[k - 1])), f.PixelX(s[k].distance), f.PixelY(value(s[k])),
                 c);
    }
    if (s.size() == 1) image.Set(f.PixelX(s[0].distance), f.PixelY(value(s[0])), c);
  };
  // 1. The surfaces.
  double lo = 1e300, hi = -1e300;
  for (const ProfileSample& p : s) {
    lo = std::min({lo, p.before, p.after});
    hi = std::max({hi, p.before, p.after});
  }
  const double pad = std::max(0.05 * (hi - lo), 0.005);
  const Frame surfaces{left, 40, plot_w, 180, 0, d1, lo - pad, hi + pad};
  polyline(
      surfaces, [](const ProfileSample& p) { return p.before; }, kBefore);
  polyline(
      surfaces, [](const ProfileSample& p) { return p.after; }, kAfter);
  DrawAxes(&image, surfaces, "", "height [m]: before (grey), after (red)");
  // 2. The change in height.
  double clo = 0, chi = 0;
  for (const ProfileSample& p : s) {
    clo = std::min(clo, p.change);
    chi = std::max(chi, p.change);
  }
  const double cpad = std::max(0.05 * (chi - clo), 1e-4);
  const Frame changes{left, 262, plot_w, 100, 0, d1, clo - cpad, chi + cpad};
  polyline(
      changes, [](const ProfileSample& p) { return p.change; }, kAfter);
  DrawAxes(&image, changes, "", "change in height [m]");
  // 3. The density change by depth (initial depth of the layers), distance along x.
  const double depth = profile.layer_bottom.empty() ? 1 : profile.layer_bottom.back();
  const Frame layers{left, 404, plot_w, 110, 0, d1, -depth, 0};
  double a = 0;
  for (const ProfileSample& p : s) {
    for (size_t k = 0; k < p.density.size(); ++k) a = std::max(a, std::fabs(double(p.density[k]) - p.initial[k]));
  }
  if (!(a > 0)) a = 1;
  for (int px = 0; px < layers.w; ++px) {
    const double d = (px + 0.5) / layers.w * d1;
    size_t k = size_t(std::lround(d / d1 * double(s.size() - 1)));
    const ProfileSample& p = s[std::min(k, s.size() - 1)];
    for (int py = 0; py < layers.h; ++py) {
      const double z = (py + 0.5) / layers.h * depth;  // depth below the top
      size_t layer = 0;
      while (layer + 1 < profile.layer_bottom.size() && z >= profile.layer_bottom[layer]) ++layer;
      const double v = p.density.empty() ? 0 : double(p.density[layer]) - p.initial[layer];
      image.Set(layers.x + px, layers.y + py, ColourOf(Palette::kDiverging, 0.5 + 0.5 * v / a));
    }
  }
  DrawAxes(&image, layers, "distance along the line [m]", "depth [m], density change");
  DrawColourBar(&image, layers.x + layers.w + 14, layers.y, 16, layers.h, Palette::kDiverging, -a, a, "kg/m^3");
  *width = image.width();
  *height = image.height();
  return WritePng(path, image);
}

}  // namespace vtim::inspect
