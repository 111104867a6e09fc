// vtim-import: creates or extends a terrain database from real files.
// Every command takes --db DB (an SQLite file or a PostgreSQL URI), copy --from and
// --to; each runs in one transaction, so a failed command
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
#include "vtim/cli/command_line.h"

namespace vtim::tools {
namespace {

using Args = std::map<std::string, std::string>;  // option without "--" -> value, as given

// Bounds of the integer options, checked by the parser (exit 2) and again where used.
struct IntBounds {
  long lo, hi;
};
constexpr IntBounds kBand{1, 65535}, kEpsg{1, 999999}, kTileCells{4, 1024};
constexpr double kMaxRci = 1000;

CLI::Option* Opt(CLI::App* c, const std::string& name, const std::string& value, const std::string& help) {
  return c->add_option("--" + name, help)->type_name(value);
}

// --db and --terrain of every command; `terrain_required` where the command needs one.
void DbAndTerrain(CLI::App* c, bool terrain_required, const std::string& terrain_help) {
  Opt(c, "db", "DB", "the terrain database: an SQLite file, or PostgreSQL: postgresql://[user@]host[:port]/name")
      ->required();
  CLI::Option* t = Opt(c, "terrain", "NAME", terrain_help);
  if (terrain_required) t->required();
}

// --epsg, --tile-cells, --rci and --uscs of the commands that make a terrain.
void NewTerrainOptions(CLI::App* c, bool epsg) {
  if (epsg) {
    Opt(c, "epsg", "CODE", "the EPSG code of the input's coordinates (checked with PROJ)")
        ->check(cli::Integer(kEpsg.lo, kEpsg.hi));
  }
  Opt(c, "tile-cells", "N", "cells along a tile's side, 4 to 1024 (default 64)")
      ->check(cli::Integer(kTileCells.lo, kTileCells.hi));
  Opt(c, "rci", "VALUE", "Rating Cone Index of the whole terrain, 0 to 1000")->check(cli::Number(0, kMaxRci));
  Opt(c, "uscs", "CLASS", "USCS soil class of the whole terrain (a symbol such as CL)");
}

// The commands and their options; the values are read back with cli::GivenOptions.
void AddCommands(CLI::App* app) {
  CLI::App* c = cli::AddCommand(app, "demo", "the built-in demo terrain");
  DbAndTerrain(c, false, "its name (default \"demo\")");

  c = cli::AddCommand(app, "dem",
                      "a new terrain from a DEM GDAL reads (GeoTIFF, ESRI ASCII grid, ...); pixel centres become grid\n"
                      "nodes. A DEM in geographic degrees is warped to the UTM zone of its centre (or --target-epsg).");
  DbAndTerrain(c, true, "the new terrain's name");
  Opt(c, "file", "RASTER", "the DEM")->required();
  Opt(c, "band", "N", "the band of heights (default 1)")->check(cli::Integer(kBand.lo, kBand.hi));
  NewTerrainOptions(c, true);
  Opt(c, "assign-epsg", "CODE", "the file's CRS is wrong: take its coordinates as this EPSG code")
      ->check(cli::Integer(kEpsg.lo, kEpsg.hi));
  Opt(c, "target-epsg", "CODE", "warp a geographic DEM to this projected EPSG code")
      ->check(cli::Integer(kEpsg.lo, kEpsg.hi));
  Opt(c, "nodata", "fill|refuse",
      "NODATA pixels: filled from the measured ground around them and marked filled (default), or refused")
      ->check(CLI::IsMember({"fill", "refuse"}));

  c = cli::AddCommand(app, "xyz", "a new terrain from scattered x,y,z points, gridded by linear interpolation");
  DbAndTerrain(c, true, "the new terrain's name");
  Opt(c, "file", "POINTS.csv", "x,y,z per line")->required();
  Opt(c, "spacing", "M", "the grid's spacing, m")->required()->check(cli::Positive("m"));
  NewTerrainOptions(c, true);
  Opt(c, "nodata", "fill|refuse",
      "NODATA pixels: filled from the measured ground around them and marked filled (default), or refused")
      ->check(CLI::IsMember({"fill", "refuse"}));

  c = cli::AddCommand(app, "crg",
                      "a new terrain from an ASAM OpenCRG road (text or binary), resampled to a grid with --margin m\n"
                      "of ground at the nearest road edge's height");
  DbAndTerrain(c, true, "the new terrain's name");
  Opt(c, "file", "ROAD.crg", "the OpenCRG file")->required();
  Opt(c, "spacing", "M", "the grid's spacing, m (default: the road's v increment)")->check(cli::Positive("m"));
  Opt(c, "margin", "M", "ground around the road, m (default 1)")->check(cli::Finite());
  NewTerrainOptions(c, true);
  Opt(c, "repair", "crlf", "crlf: restore carriage returns a text transfer stripped from a binary file");

  for (bool rci : {true, false}) {
    c = cli::AddCommand(app, rci ? "rci" : "uscs",
                        rci ? "set the Rating Cone Index of a terrain, from a raster or one value"
                            : "set the USCS soil class of a terrain, from a raster of codes 1..16 or one symbol");
    DbAndTerrain(c, true, "the terrain");
    Opt(c, "file", "RASTER", "a raster over the terrain");
    CLI::Option* value = Opt(c, "value", rci ? "V" : "CLASS",
                             rci ? "one RCI everywhere, 0 to 1000" : "one class everywhere, such as CL");
    if (rci) value->check(cli::Number(0, kMaxRci));
  }

  c = cli::AddCommand(app, "soil-map",
                      "USCS class and RCI from polygons (any vector file GDAL reads); later features win where they\n"
                      "overlap");
  DbAndTerrain(c, true, "the terrain");
  Opt(c, "file", "POLYGONS", "the vector file")->required();
  Opt(c, "uscs-field", "NAME", "the field of the USCS class");
  Opt(c, "rci-field", "NAME", "the field of the RCI");
  Opt(c, "layer-crs", "EPSG:CODE|terrain",
      "EPSG:CODE overrides the CRS the file declares; terrain: the coordinates are the terrain's");

  c = cli::AddCommand(app, "nurbs", "NURBS detail patches on a terrain");
  DbAndTerrain(c, true, "the terrain");
  Opt(c, "file", "PATCHES.json", "the patches")->required();

  c = cli::AddCommand(app, "copy",
                      "terrains whole (every terrain when no --terrain) into another database, made where missing;\n"
                      "verified by checksums and a digest before it commits");
  Opt(c, "from", "DB", "the database copied from (an SQLite file or a PostgreSQL URI)")->required();
  Opt(c, "to", "DB", "the database copied into (an SQLite file or a PostgreSQL URI)")->required();
  Opt(c, "terrain", "NAME", "the terrain to copy (default: every terrain)");

  c = cli::AddCommand(app, "soil-grid", "soil columns and layers of a terrain");
  DbAndTerrain(c, true, "the terrain");
  Opt(c, "spacing", "M", "columns this far apart, m")->required()->check(cli::Positive("m"));
  Opt(c, "layers", "SPEC", "layer thicknesses, m: \"24x0.0254\" or \"0.02,0.03,0.05,...\"")->required();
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
    if (!(*v >= 0 && *v <= kMaxRci)) return Status::InvalidArgument("--rci must be in [0, 1000]");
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
    StatusOr<int> code = ParseInt("epsg", args.at("epsg"), kEpsg.lo, kEpsg.hi);
    if (!code.ok()) return code.status();
    VTIM_RETURN_IF_ERROR(CheckEpsg("epsg", *code));  // an unknown code fails here, not at export
    info->crs = "EPSG:" + std::to_string(*code);
  }
  if (args.count("tile-cells")) {
    StatusOr<int> n = ParseInt("tile-cells", args.at("tile-cells"), kTileCells.lo, kTileCells.hi);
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
    << " nodes at " << info->grid.spacing << " m, x in [" << info->grid.served_min_x() << ", "
    << info->grid.served_max_x() << "], y in [" << info->grid.served_min_y() << ", " << info->grid.served_max_y()
    << "], heights " << info->min_height << " to " << info->max_height
    << " m, " << info->grid.tiles_x() * info->grid.tiles_y() << " tiles\n";
  *report += m.str();
  return Status::Ok();
}

Status NewTerrain(Store* store, const Args& args, const Raster& dem, std::string* report) {
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(TerrainOptions(args, &info));
  info.description = "imported from " + std::filesystem::path(dem.path).filename().string();
  NodataPolicy nodata = NodataPolicy::kFill;
  if (args.count("nodata")) {
    if (args.at("nodata") == "refuse") {
      nodata = NodataPolicy::kRefuse;
    } else if (args.at("nodata") != "fill") {
      return Status::InvalidArgument("--nodata takes 'fill' or 'refuse', not '" + args.at("nodata") + "'");
    }
  }
  StatusOr<TerrainRasters> r = RastersFromDem(dem, &info, report, nodata);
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
    std::vector<std::string> names;
    if (args.count("terrain")) names.push_back(args.at("terrain"));
    return RunCopy(args.at("from"), args.at("to"), names, report);
  }
  const std::string db = args.at("db");
  // A PostgreSQL database made by a failed import stays (empty): only files are removed.
  const bool existed = IsPostgresUri(db) || std::filesystem::exists(db);
  const bool creates = command == "demo" || command == "dem" || command == "xyz" || command == "crg";
  StoreOptions options;
  options.create_if_missing = creates;
  StatusOr<std::unique_ptr<Store>> opened = Store::Open(db, options);
  if (!opened.ok()) return opened.status();
  Store* store = opened->get();
  Status s = [&]() -> Status {
    if (command == "demo") {
      return BuildDemoTerrain(store, args.count("terrain") ? args.at("terrain") : kDemoTerrainName, report);
    }
    if (command == "dem") {
      int band = 1;
      if (args.count("band")) {
        StatusOr<int> b = ParseInt("band", args.at("band"), kBand.lo, kBand.hi);
        if (!b.ok()) return b.status();
        band = *b;
      }
      DemCrsOptions crs;
      for (auto [name, code] : {std::pair<const char*, int*>{"epsg", &crs.epsg}, {"assign-epsg", &crs.assign_epsg},
                                {"target-epsg", &crs.target_epsg}}) {
        if (!args.count(name)) continue;
        StatusOr<int> c = ParseInt(name, args.at(name), kEpsg.lo, kEpsg.hi);
        if (!c.ok()) return c.status();
        *code = *c;
      }
      StatusOr<Raster> dem = ReadDem(args.at("file"), band, crs, report);
      if (!dem.ok()) return dem.status();
      return NewTerrain(store, args, *dem, report);
    }
    if (command == "xyz") {
      StatusOr<double> spacing = ParseNumber("spacing", args.at("spacing"));
      if (!spacing.ok()) return spacing.status();
      StatusOr<Raster> grid = GridScatteredPoints(args.at("file"), *spacing);
      if (!grid.ok()) return grid.status();
      return NewTerrain(store, args, *grid, report);
    }
    if (command == "crg") {
      return NewCrgTerrain(store, args, report);
    }
    if (command == "soil-map") {
      return ApplySoilMapFile(store, args, report);
    }
    if (command == "rci" || command == "uscs") {
      return ChangeLayer(store, args, command == "rci", report);
    }
    if (command == "nurbs") {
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

// 0 done, 1 failed, 2 a bad command line (vtim/cli/command_line.h).
int main(int argc, char** argv) {
  std::unique_ptr<CLI::App> app =
      vtim::cli::NewApp("vtim-import",
                        "vtim-import: creates or extends a terrain database from real files. Each command runs in one\n"
                        "transaction: a failed command leaves the database as it was (and removes a file it had just\n"
                        "created).",
                        "Exit status: 0 done, 1 failed, 2 a bad command line.");
  app->require_subcommand(1);
  vtim::tools::AddCommands(app.get());
  if (const int exit = vtim::cli::Parse(app.get(), argc, argv); exit >= 0) return exit;
  const CLI::App* command = app->get_subcommands().front();
  std::string report;
  vtim::Status s = vtim::tools::Run(command->get_name(), vtim::cli::GivenOptions(*command), &report);
  std::cout << report;
  if (!s.ok()) {
    std::cerr << "vtim-import " << command->get_name() << ": " << s.ToString() << "\n";
    return 1;
  }
  return 0;
}
