// vtim-import: creates or extends a terrain database from real files.
// Every command takes --db FILE; each runs in one transaction, so a failed command
// leaves the database as it was (and removes a file it had just created).
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>
#include <string>

#include "copy_terrain.h"
#include "crg_resample.h"
#include "demo_terrain.h"
#include "nurbs_json.h"
#include "opencrg.h"
#include "raster.h"
#include "soil_map.h"
#include "terrain_import.h"

namespace vtim::tools {
namespace {

const char* kUsage = R"(usage: vtim-import COMMAND --db DB [options]
DB is an SQLite file, or a PostgreSQL database: postgresql://[user@]host[:port]/name
commands:
  demo       [--terrain NAME]            the built-in demo terrain (default name "demo")
  dem        --terrain NAME --file RASTER [--band N] [--epsg CODE] [--assign-epsg CODE]
             [--target-epsg CODE] [--tile-cells N]
             [--rci VALUE] [--uscs CLASS]
                                         a new terrain from a DEM GDAL reads (GeoTIFF, ESRI
                                         ASCII grid, ...); pixel centres become grid nodes
  xyz        --terrain NAME --file POINTS.csv --spacing M [--epsg CODE] [--tile-cells N]
             [--rci VALUE] [--uscs CLASS]
                                         a new terrain from scattered x,y,z points, gridded
                                         by linear interpolation
  rci        --terrain NAME (--file RASTER | --value V)     Rating Cone Index
  uscs       --terrain NAME (--file RASTER | --value CLASS) USCS soil class (raster of
                                         codes 1..16, or a symbol such as CL)
  crg        --terrain NAME --file ROAD.crg [--spacing M] [--margin M] [--epsg CODE]
             [--tile-cells N] [--rci VALUE] [--uscs CLASS] [--repair crlf]
                                         a new terrain from an ASAM OpenCRG road (text or
                                         binary), resampled to a grid (default spacing: the
                                         road's v increment) with --margin m of ground
                                         (default 1) at the nearest road edge's height
  soil-map   --terrain NAME --file POLYGONS [--uscs-field NAME] [--rci-field NAME]
             [--layer-crs EPSG:CODE|terrain]
                                         USCS class and RCI from polygons (any vector file
                                         GDAL reads); later features win where they overlap
  nurbs      --terrain NAME --file PATCHES.json             NURBS detail patches
  copy       --from DB --to DB [--terrain NAME]
                                         terrains whole (every terrain when no --terrain)
                                         into another database, made where missing;
                                         verified by checksums and a digest before commit
  soil-grid  --terrain NAME --spacing M --layers SPEC       soil columns and layers;
                                         SPEC is "24x0.0254" or "0.02,0.03,0.05,..." (m)
)";

using Args = std::map<std::string, std::string>;

Status ParseArgs(int argc, char** argv, Args* args) {
  for (int i = 2; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) != 0) return Status::InvalidArgument("unexpected argument '" + a + "'");
    if (i + 1 >= argc) return Status::InvalidArgument(a + " needs a value");
    (*args)[a.substr(2)] = argv[++i];
  }
  return Status::Ok();
}

Status Require(const Args& args, const char* key) {
  if (!args.count(key)) return Status::InvalidArgument(std::string("--") + key + " is required");
  return Status::Ok();
}

Status CheckKnown(const Args& args, std::initializer_list<const char*> known) {
  for (const auto& [k, v] : args) {
    bool ok = false;
    for (const char* n : known) ok = ok || k == n;
    if (!ok) return Status::InvalidArgument("unknown option --" + k + " for this command");
  }
  return Status::Ok();
}

StatusOr<double> ParseNumber(const std::string& key, const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v)) {
    return Status::InvalidArgument("--" + key + " '" + text + "' is not a number");
  }
  return v;
}

StatusOr<int> ParseInt(const std::string& key, const std::string& text, int lo, int hi) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < lo || v > hi) {
    return Status::InvalidArgument("--" + key + " '" + text + "' must be an integer in [" + std::to_string(lo) + ", " +
                                   std::to_string(hi) + "]");
  }
  return int(v);
}

StatusOr<std::vector<double>> ParseLayers(const std::string& spec) {
  std::vector<double> layers;
  const size_t x = spec.find('x');
  if (x != std::string::npos) {
    StatusOr<int> n = ParseInt("layers", spec.substr(0, x), 1, 256);
    if (!n.ok()) return n.status();
    StatusOr<double> t = ParseNumber("layers", spec.substr(x + 1));
    if (!t.ok()) return t.status();
    layers.assign(size_t(*n), *t);
    return layers;
  }
  std::stringstream in(spec);
  std::string item;
  while (std::getline(in, item, ',')) {
    StatusOr<double> t = ParseNumber("layers", item);
    if (!t.ok()) return t.status();
    layers.push_back(*t);
  }
  return layers;
}

// Applies --rci VALUE and --uscs CLASS (whole-terrain defaults) to new rasters.
Status ApplyDefaults(const Args& args, TerrainRasters* r) {
  if (args.count("rci")) {
    StatusOr<double> v = ParseNumber("rci", args.at("rci"));
    if (!v.ok()) return v.status();
    if (!(*v >= 0 && *v <= 1000)) return Status::InvalidArgument("--rci must be in [0, 1000]");
    std::fill(r->rci.begin(), r->rci.end(), float(*v));
  }
  if (args.count("uscs")) {
    std::optional<Uscs> c = ParseUscs(args.at("uscs"));
    if (!c || *c == Uscs::kNone) return Status::InvalidArgument("--uscs '" + args.at("uscs") + "' is not a USCS symbol");
    std::fill(r->uscs.begin(), r->uscs.end(), uint8_t(*c));
  }
  return Status::Ok();
}

// --epsg and --tile-cells of the commands that make a terrain.
Status TerrainOptions(const Args& args, TerrainInfo* info) {
  info->name = args.at("terrain");
  info->crs = "LOCAL";
  if (args.count("epsg")) {
    StatusOr<int> code = ParseInt("epsg", args.at("epsg"), 1, 999999);
    if (!code.ok()) return code.status();
    VTIM_RETURN_IF_ERROR(CheckEpsg("epsg", *code));  // an unknown code fails here, not at export
    info->crs = "EPSG:" + std::to_string(*code);
  }
  if (args.count("tile-cells")) {
    StatusOr<int> n = ParseInt("tile-cells", args.at("tile-cells"), 4, 1024);
    if (!n.ok()) return n.status();
    info->grid.tile_cells = *n;
  }
  return Status::Ok();
}

// Applies --rci and --uscs, writes the new terrain and reports its extent.
Status StoreNewTerrain(Store* store, const Args& args, TerrainInfo* info, TerrainRasters* r, std::string* report) {
  VTIM_RETURN_IF_ERROR(ApplyDefaults(args, r));
  VTIM_RETURN_IF_ERROR(WriteNewTerrain(store, info, *r));
  std::ostringstream m;
  m.precision(10);
  m << "terrain '" << info->name << "' (" << info->crs << "): " << info->grid.nodes_x << " x " << info->grid.nodes_y
    << " nodes at " << info->grid.spacing << " m, x in [" << info->grid.origin_x << ", "
    << info->grid.origin_x + info->grid.width() << "], y in [" << info->grid.origin_y << ", "
    << info->grid.origin_y + info->grid.height() << "], heights " << info->min_height << " to " << info->max_height
    << " m, " << info->grid.tiles_x() * info->grid.tiles_y() << " tiles\n";
  *report += m.str();
  return Status::Ok();
}

Status NewTerrain(Store* store, const Args& args, const Raster& dem, std::string* report) {
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(TerrainOptions(args, &info));
  info.description = "imported from " + std::filesystem::path(dem.path).filename().string();
  StatusOr<TerrainRasters> r = RastersFromDem(dem, &info, report);
  if (!r.ok()) return r.status();
  return StoreNewTerrain(store, args, &info, &*r, report);
}

// crg: a new terrain from an OpenCRG road.
Status NewCrgTerrain(Store* store, const Args& args, std::string* report) {
  CrgReadOptions read;
  if (args.count("repair")) {
    if (args.at("repair") != "crlf") return Status::InvalidArgument("--repair takes 'crlf'");
    read.restore_carriage_returns = true;
  }
  CrgGridOptions grid;
  if (args.count("spacing")) {
    StatusOr<double> v = ParseNumber("spacing", args.at("spacing"));
    if (!v.ok()) return v.status();
    if (!(*v > 0)) return Status::InvalidArgument("--spacing must be > 0 m");
    grid.spacing = *v;
  }
  if (args.count("margin")) {
    StatusOr<double> v = ParseNumber("margin", args.at("margin"));
    if (!v.ok()) return v.status();
    grid.margin = *v;
  }
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(TerrainOptions(args, &info));
  StatusOr<CrgRoad> road = ReadCrgFile(args.at("file"), read);
  if (!road.ok()) return road.status();
  *report += DescribeCrgRoad(*road);
  const CrgReferenceLine line = BuildReferenceLine(*road);
  *report += DescribeReferenceLine(*road, line);
  info.description = "imported from " + std::filesystem::path(road->path).filename().string();
  StatusOr<TerrainRasters> r = RastersFromCrg(*road, line, grid, &info, report);
  if (!r.ok()) return r.status();
  return StoreNewTerrain(store, args, &info, &*r, report);
}

// Writes changed layers back, in one transaction.
Status RewriteLayers(Store* store, const TerrainInfo& info, const TerrainRasters& r) {
  VTIM_RETURN_IF_ERROR(store->BeginWrite());
  Status s = RewriteTiles(store, info, r);
  if (!s.ok()) {
    store->Rollback();
    return s;
  }
  return store->Commit();
}

// soil-map: USCS and RCI from polygons.
Status ApplySoilMapFile(Store* store, const Args& args, std::string* report) {
  StatusOr<TerrainInfo> info = store->FindTerrain(args.at("terrain"));
  if (!info.ok()) return info.status();
  SoilMapOptions options;
  if (args.count("uscs-field")) options.uscs_field = args.at("uscs-field");
  if (args.count("rci-field")) options.rci_field = args.at("rci-field");
  if (args.count("layer-crs")) options.layer_crs = args.at("layer-crs");
  TerrainRasters r;
  VTIM_RETURN_IF_ERROR(LoadRasters(store, *info, &r));
  VTIM_RETURN_IF_ERROR(ApplySoilMap(args.at("file"), *info, options, &r, report));
  return RewriteLayers(store, *info, r);
}

// rci / uscs on a stored terrain: read the tiles, change the layer, write them back.
Status ChangeLayer(Store* store, const Args& args, bool rci, std::string* report) {
  StatusOr<TerrainInfo> info = store->FindTerrain(args.at("terrain"));
  if (!info.ok()) return info.status();
  TerrainRasters r;
  VTIM_RETURN_IF_ERROR(LoadRasters(store, *info, &r));
  if (args.count("file") == args.count("value")) return Status::InvalidArgument("give either --file or --value");
  if (args.count("file")) {
    StatusOr<Raster> raster = ReadRaster(args.at("file"));
    if (!raster.ok()) return raster.status();
    VTIM_RETURN_IF_ERROR(rci ? ApplyRciRaster(*info, *raster, &r, report) : ApplyUscsRaster(*info, *raster, &r, report));
  } else {
    Args defaults{{rci ? "rci" : "uscs", args.at("value")}};
    VTIM_RETURN_IF_ERROR(ApplyDefaults(defaults, &r));
    *report += std::string(rci ? "RCI" : "USCS") + " set to " + args.at("value") + " everywhere\n";
  }
  return RewriteLayers(store, *info, r);
}

Status Run(const std::string& command, const Args& args, std::string* report) {
  if (command == "copy") {
    VTIM_RETURN_IF_ERROR(CheckKnown(args, {"from", "to", "terrain"}));
    VTIM_RETURN_IF_ERROR(Require(args, "from"));
    VTIM_RETURN_IF_ERROR(Require(args, "to"));
    std::vector<std::string> names;
    if (args.count("terrain")) names.push_back(args.at("terrain"));
    return RunCopy(args.at("from"), args.at("to"), names, report);
  }
  VTIM_RETURN_IF_ERROR(Require(args, "db"));
  const std::string db = args.at("db");
  const bool existed = IsPostgresUri(db) || std::filesystem::exists(db);
  const bool creates = command == "demo" || command == "dem" || command == "xyz" || command == "crg";
  StoreOptions options;
  options.create_if_missing = creates;
  StatusOr<std::unique_ptr<Store>> opened = Store::Open(db, options);
  if (!opened.ok()) return opened.status();
  Store* store = opened->get();
  Status s = [&]() -> Status {
    if (command == "demo") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain"}));
      return BuildDemoTerrain(store, args.count("terrain") ? args.at("terrain") : kDemoTerrainName, report);
    }
    if (command == "dem") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "file", "band", "epsg", "assign-epsg", "target-epsg",
                                             "tile-cells", "rci", "uscs"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      VTIM_RETURN_IF_ERROR(Require(args, "file"));
      int band = 1;
      if (args.count("band")) {
        StatusOr<int> b = ParseInt("band", args.at("band"), 1, 65535);
        if (!b.ok()) return b.status();
        band = *b;
      }
      DemCrsOptions crs;
      for (auto [name, code] : {std::pair<const char*, int*>{"epsg", &crs.epsg}, {"assign-epsg", &crs.assign_epsg},
                                {"target-epsg", &crs.target_epsg}}) {
        if (!args.count(name)) continue;
        StatusOr<int> c = ParseInt(name, args.at(name), 1, 999999);
        if (!c.ok()) return c.status();
        *code = *c;
      }
      StatusOr<Raster> dem = ReadDem(args.at("file"), band, crs, report);
      if (!dem.ok()) return dem.status();
      return NewTerrain(store, args, *dem, report);
    }
    if (command == "xyz") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "file", "spacing", "epsg", "tile-cells", "rci", "uscs"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      VTIM_RETURN_IF_ERROR(Require(args, "file"));
      VTIM_RETURN_IF_ERROR(Require(args, "spacing"));
      StatusOr<double> spacing = ParseNumber("spacing", args.at("spacing"));
      if (!spacing.ok()) return spacing.status();
      StatusOr<Raster> grid = GridScatteredPoints(args.at("file"), *spacing);
      if (!grid.ok()) return grid.status();
      return NewTerrain(store, args, *grid, report);
    }
    if (command == "crg") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "file", "spacing", "margin", "epsg", "tile-cells", "rci",
                                             "uscs", "repair"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      VTIM_RETURN_IF_ERROR(Require(args, "file"));
      return NewCrgTerrain(store, args, report);
    }
    if (command == "soil-map") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "file", "uscs-field", "rci-field", "layer-crs"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      VTIM_RETURN_IF_ERROR(Require(args, "file"));
      return ApplySoilMapFile(store, args, report);
    }
    if (command == "rci" || command == "uscs") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "file", "value"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      return ChangeLayer(store, args, command == "rci", report);
    }
    if (command == "nurbs") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "file"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      VTIM_RETURN_IF_ERROR(Require(args, "file"));
      StatusOr<TerrainInfo> info = store->FindTerrain(args.at("terrain"));
      if (!info.ok()) return info.status();
      StatusOr<std::vector<NurbsPatch>> patches = ReadNurbsFile(args.at("file"), info->grid);
      if (!patches.ok()) return patches.status();
      VTIM_RETURN_IF_ERROR(store->BeginWrite());
      for (NurbsPatch& p : *patches) {
        Status a = store->AddNurbsPatch(info->grid.terrain, &p);
        if (!a.ok()) {
          store->Rollback();
          return a;
        }
      }
      VTIM_RETURN_IF_ERROR(store->Commit());
      *report += "added " + std::to_string(patches->size()) + " NURBS patches to '" + info->name + "'\n";
      return Status::Ok();
    }
    if (command == "soil-grid") {
      VTIM_RETURN_IF_ERROR(CheckKnown(args, {"db", "terrain", "spacing", "layers"}));
      VTIM_RETURN_IF_ERROR(Require(args, "terrain"));
      VTIM_RETURN_IF_ERROR(Require(args, "spacing"));
      VTIM_RETURN_IF_ERROR(Require(args, "layers"));
      StatusOr<TerrainInfo> info = store->FindTerrain(args.at("terrain"));
      if (!info.ok()) return info.status();
      StatusOr<double> spacing = ParseNumber("spacing", args.at("spacing"));
      if (!spacing.ok()) return spacing.status();
      StatusOr<std::vector<double>> layers = ParseLayers(args.at("layers"));
      if (!layers.ok()) return layers.status();
      VTIM_RETURN_IF_ERROR(store->SetSoilGrid(info->grid.terrain, *spacing, *layers));
      *report += "soil grid of '" + info->name + "': " + std::to_string(layers->size()) + " layers, columns " +
                 args.at("spacing") + " m apart\n";
      return Status::Ok();
    }
    return Status::InvalidArgument("unknown command '" + command + "'");
  }();
  if (!s.ok() && creates && !existed) {
    opened->reset();
    for (const char* suffix : {"", "-wal", "-shm", ".lock"}) std::filesystem::remove(db + suffix);
  }
  return s;
}

}  // namespace
}  // namespace vtim::tools

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::cout << vtim::tools::kUsage;
    return argc < 2 ? 2 : 0;
  }
  vtim::tools::Args args;
  vtim::Status s = vtim::tools::ParseArgs(argc, argv, &args);
  std::string report;
  if (s.ok()) s = vtim::tools::Run(argv[1], args, &report);
  std::cout << report;
  if (!s.ok()) {
    std::cerr << "vtim-import " << argv[1] << ": " << s.ToString() << "\n";
    return 1;
  }
  return 0;
}
