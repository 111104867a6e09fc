#include "soil_map.h"

#include <gdal_priv.h>
#include <ogr_geometry.h>
#include <ogr_spatialref.h>
#include <ogrsf_frmts.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include "raster.h"
#include "vtim/tile/uscs.h"

namespace vtim::tools {
namespace {

constexpr double kMaxRci = 1000;  // as for RCI rasters (terrain_import.cc)

struct Point {
  double x, y;
};
using Ring = std::vector<Point>;
struct Polygon {
  std::vector<Ring> rings;  // the outer ring first, then the holes; terrain-local m
};
struct SoilFeature {
  Uscs uscs;
  float rci;
  std::vector<Polygon> polygons;
};

std::string CrsName(const OGRSpatialReference* srs) {
  const char* auth = srs->GetAuthorityName(nullptr);
  const char* code = srs->GetAuthorityCode(nullptr);
  if (auth && code) return std::string(auth) + ":" + code;
  const char* name = srs->GetName();
  return name ? std::string("'") + name + "'" : "an unnamed CRS";
}

StatusOr<std::unique_ptr<OGRSpatialReference>> EpsgCrs(const std::string& crs, const std::string& what) {
  auto srs = std::make_unique<OGRSpatialReference>();
  char* end = nullptr;
  const long code = crs.rfind("EPSG:", 0) == 0 ? std::strtol(crs.c_str() + 5, &end, 10) : 0;
  if (code <= 0 || *end != '\0' || srs->importFromEPSG(int(code)) != OGRERR_NONE) {
    return Status::InvalidArgument(what + " '" + crs + "' is not an EPSG code GDAL knows");
  }
  srs->SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  return srs;
}

// The transformation from the layer's coordinates to the terrain's world frame;
// null for none. Adds a report line saying which rule applied.
StatusOr<std::unique_ptr<OGRCoordinateTransformation>> LayerTransform(const std::string& path, OGRLayer* layer,
                                                                      const TerrainInfo& info,
                                                                      const SoilMapOptions& options,
                                                                      std::string* report) {
  std::unique_ptr<OGRCoordinateTransformation> none;
  if (options.layer_crs == "terrain") {
    *report += "soil map: coordinates taken in the terrain's frame (--layer-crs terrain)\n";
    return none;
  }
  std::unique_ptr<OGRSpatialReference> source;
  if (!options.layer_crs.empty()) {
    StatusOr<std::unique_ptr<OGRSpatialReference>> s = EpsgCrs(options.layer_crs, "--layer-crs");
    if (!s.ok()) return s.status();
    source = std::move(s).value();
  } else if (const OGRSpatialReference* declared = layer->GetSpatialRef()) {
    source.reset(declared->Clone());
    source->SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  }
  if (!source) {
    *report += "soil map: the layer has no CRS; coordinates taken in the terrain's frame\n";
    return none;
  }
  if (info.crs == "LOCAL") {
    return Status::InvalidArgument(
        path + ": the layer is in " + CrsName(source.get()) + " but terrain '" + info.name +
        "' is LOCAL (no CRS), so there is nothing to project to; pass --layer-crs terrain if the coordinates are "
        "in the terrain's frame (a GeoJSON without a \"crs\" member is WGS 84 by definition)");
  }
  StatusOr<std::unique_ptr<OGRSpatialReference>> target = EpsgCrs(info.crs, "the terrain's CRS");
  if (!target.ok()) return target.status();
  if (source->IsSame(target->get())) {
    *report += "soil map: the layer is in " + CrsName(source.get()) + ", as the terrain\n";
    return none;
  }
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(source.get(), target->get()));
  if (!ct) {
    return Status::InvalidArgument(path + ": cannot reproject from " + CrsName(source.get()) + " to " + info.crs +
                                   ": " + LastGdalError());
  }
  *report += "soil map: reprojected from " + CrsName(source.get()) + " to " + info.crs + "\n";
  return ct;
}

// The polygons of `geometry` in terrain-local coordinates.
Status CollectPolygons(const std::string& where, const OGRGeometry* geometry, const TerrainGrid& grid,
                       OGRCoordinateTransformation* ct, std::vector<Polygon>* out) {
  if (!geometry || geometry->IsEmpty()) return Status::InvalidArgument(where + ": no geometry");
  std::unique_ptr<OGRGeometry> g(geometry->hasCurveGeometry() ? geometry->getLinearGeometry() : geometry->clone());
  if (ct && g->transform(ct) != OGRERR_NONE) {
    return Status::InvalidArgument(where + ": cannot reproject the geometry: " + LastGdalError());
  }
  std::vector<const OGRPolygon*> parts;
  const OGRwkbGeometryType type = wkbFlatten(g->getGeometryType());
  if (type == wkbPolygon) {
    parts.push_back(g->toPolygon());
  } else if (type == wkbMultiPolygon) {
    for (const OGRPolygon* p : *g->toMultiPolygon()) parts.push_back(p);
  } else {
    return Status::InvalidArgument(where + ": the geometry is a " + OGRGeometryTypeToName(type) +
                                   ", not a polygon");
  }
  for (const OGRPolygon* p : parts) {
    Polygon poly;
    for (int r = -1; r < p->getNumInteriorRings(); ++r) {
      const OGRLinearRing* ring = r < 0 ? p->getExteriorRing() : p->getInteriorRing(r);
      if (!ring) continue;
      Ring pts;
      for (int k = 0; k < ring->getNumPoints(); ++k) {
        pts.push_back({ring->getX(k) - grid.origin_x, ring->getY(k) - grid.origin_y});
      }
      if (pts.size() >= 3) poly.rings.push_back(std::move(pts));
    }
    if (!poly.rings.empty()) out->push_back(std::move(poly));
  }
  return Status::Ok();
}

// A USCS class given as a symbol ("CL") or a code ("10"); never kNone.
std::optional<Uscs> ParseUscsField(const std::string& text) {
  char* end = nullptr;
  const long code = std::strtol(text.c_str(), &end, 10);
  if (!text.empty() && *end == '\0') {
    if (code >= 1 && code < kUscsCount) return Uscs(code);
    return std::nullopt;
  }
  std::optional<Uscs> c = ParseUscs(text);
  if (c == Uscs::kNone) return std::nullopt;
  return c;
}

StatusOr<SoilFeature> ReadFeature(const std::string& where, OGRFeature* f, int uscs_index, int rci_index,
                                  const SoilMapOptions& options) {
  SoilFeature s;
  if (!f->IsFieldSetAndNotNull(uscs_index)) {
    return Status::InvalidArgument(where + ": field '" + options.uscs_field + "' is not set");
  }
  const std::string text = f->GetFieldAsString(uscs_index);
  const std::optional<Uscs> c = ParseUscsField(text);
  if (!c) {
    return Status::InvalidArgument(where + ": field '" + options.uscs_field + "' is '" + text +
                                   "', not a USCS symbol (GW, GP, ..., PT, CUSTOM) or code 1..16");
  }
  s.uscs = *c;
  if (!f->IsFieldSetAndNotNull(rci_index)) {
    return Status::InvalidArgument(where + ": field '" + options.rci_field + "' is not set");
  }
  const std::string rci_text = f->GetFieldAsString(rci_index);
  char* end = nullptr;
  const double rci = std::strtod(rci_text.c_str(), &end);
  if (rci_text.empty() || *end != '\0' || !(rci >= 0 && rci <= kMaxRci)) {
    return Status::InvalidArgument(where + ": field '" + options.rci_field + "' is '" + rci_text +
                                   "', not an RCI in [0, 1000]");
  }
  s.rci = float(rci);
  return s;
}

// Sets owner[cell] = feature for every cell whose centre the polygon holds (even-odd
// over its rings, half-open crossings).
size_t FillPolygon(const Polygon& poly, const TerrainGrid& g, int32_t feature, std::vector<int32_t>* owner) {
  double y0 = 1e300, y1 = -1e300;
  for (const Point& p : poly.rings[0]) {
    y0 = std::min(y0, p.y);
    y1 = std::max(y1, p.y);
  }
  const double s = g.spacing;
  const int j0 = std::max(0, int(std::ceil(y0 / s - 0.5))), j1 = std::min(g.cells_y() - 1, int(std::floor(y1 / s - 0.5)));
  std::vector<double> xs;
  size_t set = 0;
  for (int j = j0; j <= j1; ++j) {
    const double yc = (j + 0.5) * s;
    xs.clear();
    for (const Ring& ring : poly.rings) {
      for (size_t k = 0; k < ring.size(); ++k) {
        const Point& a = ring[k];
        const Point& b = ring[(k + 1) % ring.size()];
        if ((a.y <= yc && yc < b.y) || (b.y <= yc && yc < a.y)) xs.push_back(a.x + (yc - a.y) * (b.x - a.x) / (b.y - a.y));
      }
    }
    std::sort(xs.begin(), xs.end());
    for (size_t k = 0; k + 1 < xs.size(); k += 2) {
      const int i0 = std::max(0, int(std::ceil(xs[k] / s - 0.5)));
      const int i1 = std::min(g.cells_x(), int(std::ceil(xs[k + 1] / s - 0.5)));
      for (int i = i0; i < i1; ++i) (*owner)[size_t(j) * g.cells_x() + i] = feature;
      set += size_t(std::max(0, i1 - i0));
    }
  }
  return set;
}

}  // namespace

Status ApplySoilMap(const std::string& path, const TerrainInfo& info, const SoilMapOptions& options,
                    TerrainRasters* rasters, std::string* report) {
  RegisterGdalOnce();
  std::unique_ptr<GDALDataset> ds(GDALDataset::Open(path.c_str(), GDAL_OF_VECTOR | GDAL_OF_READONLY));
  if (!ds) {
    VTIM_RETURN_IF_ERROR(WhyGdalCannotOpen(path));  // a missing file is no GDAL matter
    return Status::InvalidArgument(path + ": not a vector file GDAL can read: " + LastGdalError());
  }
  if (ds->GetLayerCount() < 1) return Status::InvalidArgument(path + ": has no layer");
  OGRLayer* layer = ds->GetLayer(0);
  OGRFeatureDefn* defn = layer->GetLayerDefn();
  const int uscs_index = defn->GetFieldIndex(options.uscs_field.c_str());
  const int rci_index = defn->GetFieldIndex(options.rci_field.c_str());
  for (const auto& [index, name, flag] : {std::tuple{uscs_index, options.uscs_field, "--uscs-field"},
                                          std::tuple{rci_index, options.rci_field, "--rci-field"}}) {
    if (index >= 0) continue;
    std::string fields;
    for (int k = 0; k < defn->GetFieldCount(); ++k) fields += std::string(k ? ", " : "") + defn->GetFieldDefn(k)->GetNameRef();
    return Status::InvalidArgument(path + ": layer '" + layer->GetName() + "' has no field '" + name + "' (it has: " +
                                   (fields.empty() ? "none" : fields) + "); name the field with " + flag);
  }
  StatusOr<std::unique_ptr<OGRCoordinateTransformation>> ct = LayerTransform(path, layer, info, options, report);
  if (!ct.ok()) return ct.status();
  std::vector<SoilFeature> features;
  layer->ResetReading();
  for (OGRFeatureUniquePtr f(layer->GetNextFeature()); f; f.reset(layer->GetNextFeature())) {
    const std::string where = path + ": feature " + std::to_string(features.size());
    StatusOr<SoilFeature> s = ReadFeature(where, f.get(), uscs_index, rci_index, options);
    if (!s.ok()) return s.status();
    VTIM_RETURN_IF_ERROR(CollectPolygons(where, f->GetGeometryRef(), info.grid, ct->get(), &s->polygons));
    features.push_back(std::move(s).value());
  }
  if (features.empty()) return Status::InvalidArgument(path + ": the layer has no features");
  std::vector<int32_t> owner(rasters->uscs.size(), -1);
  size_t empty_features = 0;
  for (size_t k = 0; k < features.size(); ++k) {
    size_t set = 0;
    for (const Polygon& p : features[k].polygons) set += FillPolygon(p, info.grid, int32_t(k), &owner);
    empty_features += set == 0;
  }
  size_t per_class[kUscsCount] = {}, kept = 0;
  for (size_t cell = 0; cell < owner.size(); ++cell) {
    if (owner[cell] < 0) {
      ++kept;
      continue;
    }
    const SoilFeature& f = features[size_t(owner[cell])];
    rasters->uscs[cell] = uint8_t(f.uscs);
    rasters->rci[cell] = f.rci;
    ++per_class[size_t(f.uscs)];
  }
  if (kept == owner.size()) {
    return Status::InvalidArgument(path + ": no polygon covers a cell centre of terrain '" + info.name + "'");
  }
  std::ostringstream m;
  m << "soil map: " << features.size() << " features of layer '" << layer->GetName() << "' set "
    << owner.size() - kept << " cells:";
  for (int c = 1; c < kUscsCount; ++c) {
    if (per_class[c]) m << " " << UscsName(Uscs(c)) << " " << per_class[c];
  }
  m << "; " << kept << " cells outside every polygon kept";
  if (empty_features) m << "; " << empty_features << " features cover no cell centre";
  m << "\n";
  *report += m.str();
  return Status::Ok();
}

}  // namespace vtim::tools
