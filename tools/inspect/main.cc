// vtim-inspect: reads a terrain database (or one of its snapshots) and reports what
// the vehicles did to the soil: totals, maps, cross-sections, differences between
// snapshots, GeoTIFF and VTK exports. The file is opened read-only and never written,
// so it is safe beside a running vtim-server (WAL lets readers in while it writes).
// docs/TOOLS.md documents every command with an example.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>

#include "args.h"
#include "export.h"
#include "layers.h"
#include "profile.h"
#include "render.h"
#include "serve.h"
#include "soil_view.h"
#include "summary.h"
#include "surface.h"
#include "vtim/cli/command_line.h"

namespace vtim::inspect {
namespace {

const char* kDescription = R"(vtim-inspect: reads a vtim terrain database read-only (safe while
vtim-server runs): an SQLite file, or a PostgreSQL database postgresql://[user@]host[:port]/name. Positions are world coordinates in m; SNAP is a snapshot's name or "current"
(the present state as last written by the server; the default). The default box is the disturbed
columns and 1 m around them; --px defaults to the soil column spacing.)";

// Every option of the commands, with its value's name and its help.
struct OptionHelp {
  const char* name;
  const char* value;
  const char* help;
  enum Check { kText, kNumber, kPositive } check = kText;  // checked by the parser (exit 2)
};
const OptionHelp kOptions[] = {
    {"db", "DB", "the terrain database, opened read-only: an SQLite file or a postgresql:// URI"},
    {"terrain", "NAME", "the terrain"},
    {"snapshot", "SNAP", "a snapshot, or current (default)"},
    {"layer", "LAYER",
     "dz (change in height), berm, density (change at --depth), energy (per area), relief, filled (1 where the "
     "ground was filled at import, not measured)"},
    {"depth", "M", "the depth of --layer density, m", OptionHelp::kNumber},
    {"z-factor", "F", "--layer relief: heights times F, in (0, 1000] (default 1)", OptionHelp::kPositive},
    {"bbox", "x0,y0,x1,y1", "the box to draw, world m"},
    {"px", "M", "pixel size, m", OptionHelp::kPositive},
    {"grid", "source", "source: the source's own grid (a DEM's origin and pixel size) over the whole terrain"},
    {"out", "FILE", "the file to write (profile: a PREFIX of PREFIX.csv and PREFIX.png)"},
    {"from", "x,y", "the profile's start, world m"},
    {"to", "x,y", "the profile's end, world m"},
    {"step", "M", "distance between samples, m (default: the soil column spacing)", OptionHelp::kPositive},
    {"a", "SNAP", "the state subtracted"},
    {"b", "SNAP", "the state it is subtracted from"},
    {"format", "geotiff|vtk", "geotiff: one layer; vtk: the layered soil density (ImageData)"},
    {"encoding", "base64|ascii", "--format vtk: the data's encoding (default base64)"},
    {"listen", "127.0.0.1:PORT", "serve: the loopback address of the web view (default 127.0.0.1:8080; :0 a free port)"},
};

std::string G(double v, int digits = 6) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*g", digits, v);
  return text;
}

std::string GridText(const RasterGrid& g) {
  return std::to_string(g.nx) + " x " + std::to_string(g.ny) + " pixels of " + G(g.px) + " m from (" + G(g.x0, 12) +
         ", " + G(g.y0, 12) + ") to (" + G(g.x0 + g.nx * g.px, 12) + ", " + G(g.y0 + g.ny * g.px, 12) + ")";
}

void Range(const Raster& r, double* lo, double* hi) {
  *lo = *hi = r.values.empty() ? 0 : r.values[0];
  for (float v : r.values) {
    *lo = std::min(*lo, double(v));
    *hi = std::max(*hi, double(v));
  }
}

// Colours and range of a map of `layer` (difference: a signed difference of it).
MapPicture PictureOf(const LayerSpec& spec, const Raster& r, bool difference, const std::string& title) {
  MapPicture p;
  double lo = 0, hi = 0;
  Range(r, &lo, &hi);
  p.title = title;
  p.unit = LayerUnit(spec.layer);
  const bool signed_values = difference || spec.layer == Layer::kDz || spec.layer == Layer::kDensity;
  if (signed_values) {
    const double a = std::max({std::fabs(lo), std::fabs(hi), 1e-30});
    p.palette = Palette::kDiverging;
    p.lo = -a;
    p.hi = a;
  } else {
    p.palette = Palette::kSequential;
    p.lo = 0;
    p.hi = std::max(hi, 1e-30);
  }
  return p;
}

std::string LayerTitle(const LayerSpec& spec) {
  std::string t = LayerName(spec.layer);
  if (spec.layer == Layer::kDensity)
    t += " change at " + G(spec.depth) + " m (layer " + std::to_string(spec.soil_layer) + ")";
  return t + " [" + LayerUnit(spec.layer) + "]";
}

Status WriteMap(const std::string& out, const Raster& raster, const MapPicture& picture, std::ostream& report,
                const std::string& what) {
  MapLayout layout;
  const Image image = RenderMap(raster, picture, &layout);
  VTIM_RETURN_IF_ERROR(WritePng(out, image));
  report << "wrote " << out << ": " << layout.width << " x " << layout.height << " px; map of " << GridText(raster.grid)
         << ", " << layout.scale << " px per pixel, at (" << layout.left << ", " << layout.top << "); " << what << "\n";
  return Status::Ok();
}

Status Map(Store* store, const Args& args, std::ostream& report) {
  StatusOr<SoilView> view = SoilView::Open(store, args.at("terrain"), Get(args, "snapshot", kCurrentState));
  if (!view.ok()) return view.status();
  StatusOr<LayerSpec> spec = ParseLayer(args.at("layer"), Get(args, "depth", ""), view->terrain());
  if (!spec.ok()) return spec.status();
  double z_factor = 1;
  if (args.count("z-factor")) {
    if (spec->layer != Layer::kRelief) return Status::InvalidArgument("--z-factor is for --layer relief only");
    StatusOr<double> z = ParseNumber("z-factor", args.at("z-factor"));
    if (!z.ok()) return z.status();
    if (!(*z > 0 && *z <= 1000))
      return Status::InvalidArgument("--z-factor " + args.at("z-factor") + " must be in (0, 1000]");
    z_factor = *z;
  }
  TouchedBox touched;
  if (!args.count("bbox") && !args.count("grid")) VTIM_RETURN_IF_ERROR(FindTouched(*view, &touched));
  StatusOr<RasterGrid> grid = GridFor(*view, touched, args);
  if (!grid.ok()) return grid.status();
  SurfaceSampler surface(store, view->terrain());
  Raster raster;
  VTIM_RETURN_IF_ERROR(ReadLayer(*view, &surface, *spec, *grid, &raster));
  double lo = 0, hi = 0;
  Range(raster, &lo, &hi);
  const std::string title = LayerTitle(*spec) + ": " + view->terrain().name + ", " + view->state_name();
  const std::string what = std::string(LayerName(spec->layer)) + (spec->layer == Layer::kRelief ? " height" : "") +
                           " from " + G(lo) + " to " + G(hi) + " " + LayerUnit(spec->layer);
  if (spec->layer == Layer::kRelief) {
    Raster shade = raster;
    shade.values = Hillshade(raster, z_factor);
    MapPicture p{"relief (sun 315 deg, 45 deg up, heights x " + G(z_factor) + "): " + view->terrain().name + ", " +
                     view->state_name(),
                 "shade", Palette::kGrey, 0, 1};
    return WriteMap(args.at("out"), shade, p, report, what);
  }
  return WriteMap(args.at("out"), raster, PictureOf(*spec, raster, false, title), report, what);
}

Status Diff(Store* store, const Args& args, std::ostream& report) {
  StatusOr<SoilView> a = SoilView::Open(store, args.at("terrain"), args.at("a"), "a");
  if (!a.ok()) return a.status();
  StatusOr<SoilView> b = SoilView::Open(store, args.at("terrain"), args.at("b"), "b");
  if (!b.ok()) return b.status();
  StatusOr<LayerSpec> spec = ParseLayer(args.at("layer"), Get(args, "depth", ""), a->terrain());
  if (!spec.ok()) return spec.status();
  if (spec->layer == Layer::kRelief) {
    return Status::InvalidArgument("--layer relief: a difference of shaded reliefs means nothing; use --layer dz");
  }
  TouchedBox touched, tb;
  if (!args.count("bbox")) {
    VTIM_RETURN_IF_ERROR(FindTouched(*a, &touched));
    VTIM_RETURN_IF_ERROR(FindTouched(*b, &tb));
    if (!touched.valid) {
      touched = tb;
    } else if (tb.valid) {
      touched = TouchedBox{true, std::min(touched.i0, tb.i0), std::min(touched.j0, tb.j0), std::max(touched.i1, tb.i1),
                           std::max(touched.j1, tb.j1)};
    }
  }
  StatusOr<RasterGrid> grid = GridFor(*a, touched, args);
  if (!grid.ok()) return grid.status();
  SurfaceSampler surface(store, a->terrain());
  Raster ra, rb;
  VTIM_RETURN_IF_ERROR(ReadLayer(*a, &surface, *spec, *grid, &ra));
  VTIM_RETURN_IF_ERROR(ReadLayer(*b, &surface, *spec, *grid, &rb));
  for (size_t i = 0; i < rb.values.size(); ++i) rb.values[i] -= ra.values[i];
  double lo = 0, hi = 0;
  Range(rb, &lo, &hi);
  const std::string title =
      LayerTitle(*spec) + ": " + a->terrain().name + ", " + b->state_name() + " - " + a->state_name();
  const std::string what = std::string(LayerName(spec->layer)) + " of '" + b->state_name() + "' - '" + a->state_name() +
                           "' from " + G(lo) + " to " + G(hi) + " " + LayerUnit(spec->layer);
  return WriteMap(args.at("out"), rb, PictureOf(*spec, rb, true, title), report, what);
}

Status ProfileCommand(Store* store, const Args& args, std::ostream& report) {
  StatusOr<SoilView> view = SoilView::Open(store, args.at("terrain"), Get(args, "snapshot", kCurrentState));
  if (!view.ok()) return view.status();
  StatusOr<WorldBox> from = ParsePoint("from", args.at("from"));
  if (!from.ok()) return from.status();
  StatusOr<WorldBox> to = ParsePoint("to", args.at("to"));
  if (!to.ok()) return to.status();
  double step = view->spacing();
  if (args.count("step")) {
    StatusOr<double> s = ParsePositive("step", args.at("step"));
    if (!s.ok()) return s.status();
    step = *s;
  }
  SurfaceSampler surface(store, view->terrain());
  Profile profile;
  VTIM_RETURN_IF_ERROR(SampleProfile(*view, &surface, from->x0, from->y0, to->x0, to->y0, step, &profile));
  const std::string prefix = args.at("out");
  VTIM_RETURN_IF_ERROR(WriteProfileCsv(prefix + ".csv", profile));
  int w = 0, h = 0;
  const std::string title = "profile: " + view->terrain().name + ", " + view->state_name() + ", (" + G(from->x0, 10) +
                            ", " + G(from->y0, 10) + ") to (" + G(to->x0, 10) + ", " + G(to->y0, 10) + ")";
  VTIM_RETURN_IF_ERROR(WriteProfilePng(prefix + ".png", profile, title, &w, &h));
  const ProfileSample* deepest = &profile.samples[0];
  for (const ProfileSample& p : profile.samples) {
    if (p.change < deepest->change) deepest = &p;
  }
  report << "wrote " << prefix << ".csv: " << profile.samples.size() << " samples every " << G(step)
         << " m; deepest change " << G(deepest->change) << " m at distance " << G(deepest->distance) << " m ("
         << G(deepest->x, 10) << ", " << G(deepest->y, 10) << ")\n";
  report << "wrote " << prefix << ".png: " << w << " x " << h << " px\n";
  return Status::Ok();
}

Status Export(Store* store, const Args& args, std::ostream& report) {
  const std::string format = args.at("format");
  if (format != "geotiff" && format != "vtk") {
    return Status::InvalidArgument("--format '" + format + "' is not geotiff or vtk");
  }
  StatusOr<SoilView> view = SoilView::Open(store, args.at("terrain"), Get(args, "snapshot", kCurrentState));
  if (!view.ok()) return view.status();
  LayerSpec spec;
  if (format == "geotiff") {
    if (args.count("encoding")) return Status::InvalidArgument("--encoding is for --format vtk only");
    VTIM_RETURN_IF_ERROR(Require(args, "layer"));
    StatusOr<LayerSpec> s = ParseLayer(args.at("layer"), Get(args, "depth", ""), view->terrain());
    if (!s.ok()) return s.status();
    spec = *s;
  } else {
    if (args.count("layer") && args.at("layer") != "density") {
      return Status::InvalidArgument("--format vtk writes the layered density; --layer '" + args.at("layer") +
                                     "' is not density");
    }
    if (args.count("depth")) return Status::InvalidArgument("--depth: --format vtk writes every layer");
  }
  TouchedBox touched;
  if (!args.count("bbox") && !args.count("grid")) VTIM_RETURN_IF_ERROR(FindTouched(*view, &touched));
  StatusOr<RasterGrid> grid = GridFor(*view, touched, args);
  if (!grid.ok()) return grid.status();
  SurfaceSampler surface(store, view->terrain());
  std::string note;
  if (format == "geotiff") {
    Raster raster;
    VTIM_RETURN_IF_ERROR(ReadLayer(*view, &surface, spec, *grid, &raster));
    VTIM_RETURN_IF_ERROR(WriteGeoTiff(args.at("out"), raster, view->terrain().crs, spec, view->state_name(), &note));
    double lo = 0, hi = 0, t[6];
    Range(raster, &lo, &hi);
    GeoTransformOf(*grid, t);
    report << "wrote " << args.at("out") << ": GeoTIFF, " << GridText(*grid) << ", Float32 " << LayerName(spec.layer)
           << (spec.layer == Layer::kRelief ? " height (world z)" : "") << " from " << G(lo) << " to " << G(hi) << " "
           << LayerUnit(spec.layer) << ", " << view->terrain().crs << ", geotransform (" << G(t[0], 12) << ", "
           << G(t[1]) << ", 0, " << G(t[3], 12) << ", 0, " << G(t[5]) << ")\n";
  } else {
    const std::string encoding = Get(args, "encoding", "base64");
    if (encoding != "base64" && encoding != "ascii") {
      return Status::InvalidArgument("--encoding '" + encoding + "' is not base64 or ascii");
    }
    VTIM_RETURN_IF_ERROR(WriteVti(args.at("out"), *view, &surface, *grid,
                                  encoding == "ascii" ? VtkEncoding::kAscii : VtkEncoding::kBase64, &note));
    report << "wrote " << args.at("out") << ": VTK ImageData (" << encoding << "), " << grid->nx << " x " << grid->ny
           << " x " << view->layers() << " points, density and density_change in kg/m^3, " << GridText(*grid) << "\n";
  }
  if (!note.empty()) report << "note: " << note << "\n";
  return Status::Ok();
}

Status Summary(Store* store, const Args& args, std::ostream& report) {
  std::vector<TerrainInfo> terrains;
  VTIM_RETURN_IF_ERROR(store->ListTerrains(&terrains));
  report << "database " << store->path() << ": schema version " << store->schema_version() << ", " << terrains.size()
         << " terrains (opened read-only)\n";
  std::vector<std::string> names;
  if (args.count("terrain")) {
    names.push_back(args.at("terrain"));
  } else {
    for (const TerrainInfo& t : terrains) names.push_back(t.name);
  }
  for (const std::string& name : names) {
    StatusOr<SoilView> view = SoilView::Open(store, name, Get(args, "snapshot", kCurrentState));
    if (!view.ok()) return view.status();
    VTIM_RETURN_IF_ERROR(PrintTerrainSummary(*view, report));
  }
  return Status::Ok();
}

struct Command {
  const char* name;
  const char* help;
  std::vector<const char*> known, required;
  Status (*run)(Store*, const Args&, std::ostream&);
};

const Command kCommands[] = {
    {"summary",
     "terrains, snapshots, touched area, rut depth, displaced and berm volume, compaction, energy, and the\n"
     "sessions the server recorded",
     {"db", "terrain", "snapshot"},
     {"db"},
     Summary},
    {"map",
     "a map of one layer as PNG (relief: the deformed surface shaded, heights x --z-factor)",
     {"db", "terrain", "layer", "depth", "z-factor", "snapshot", "bbox", "px", "grid", "out"},
     {"db", "terrain", "layer", "out"},
     Map},
    {"profile",
     "surface before and after and density by depth along a line: PREFIX.csv, PREFIX.png",
     {"db", "terrain", "from", "to", "step", "snapshot", "out"},
     {"db", "terrain", "from", "to", "out"},
     ProfileCommand},
    {"diff",
     "the map of snapshot b - snapshot a of one layer (dz, berm, density or energy) as PNG",
     {"db", "terrain", "a", "b", "layer", "depth", "bbox", "px", "out"},
     {"db", "terrain", "a", "b", "layer", "out"},
     Diff},
    {"export",
     "--format geotiff: one layer as a GeoTIFF (FILE.tif); --format vtk: layered soil density (FILE.vti)",
     {"db", "terrain", "layer", "depth", "format", "encoding", "snapshot", "bbox", "px", "grid", "out"},
     {"db", "terrain", "format", "out"},
     Export},
    {"serve",
     "a live web view of the database (loopback only): layers, profiles, snapshots; until SIGINT or SIGTERM",
     {"db", "listen"},
     {"db"},
     Serve},
};

const OptionHelp& HelpOf(const char* name) {
  for (const OptionHelp& o : kOptions) {
    if (std::string(o.name) == name) return o;
  }
  std::abort();  // every option of kCommands has its help in kOptions
}

// 0 done, 1 failed, 2 bad command line (a bad value too).
int Main(int argc, char** argv) {
  std::unique_ptr<CLI::App> app =
      cli::NewApp("vtim-inspect", kDescription, "Exit status: 0 done, 1 failed, 2 a bad command line.");
  app->require_subcommand(1);
  for (const Command& c : kCommands) {
    CLI::App* sub = cli::AddCommand(app.get(), c.name, c.help);
    for (const char* key : c.known) {
      const OptionHelp& h = HelpOf(key);
      CLI::Option* o = sub->add_option(std::string("--") + key, h.help)->type_name(h.value);
      if (h.check == OptionHelp::kNumber) o->check(cli::Finite());
      if (h.check == OptionHelp::kPositive) o->check(cli::Positive(key == std::string("z-factor") ? "" : "m"));
      for (const char* r : c.required) {
        if (std::string(r) == key) o->required();
      }
    }
  }
  if (const int exit = cli::Parse(app.get(), argc, argv); exit >= 0) return exit;
  const CLI::App* chosen = app->get_subcommands().front();
  const Command* command = nullptr;
  for (const Command& c : kCommands) {
    if (chosen->get_name() == c.name) command = &c;
  }
  const Args args = cli::GivenOptions(*chosen);
  std::ostringstream report;
  StatusOr<std::unique_ptr<Store>> store = OpenReadOnly(args.at("db"));
  Status s = store.ok() ? command->run(store->get(), args, report) : store.status();
  std::cout << report.str();
  if (!s.ok()) {
    std::cerr << "vtim-inspect " << command->name << ": " << s.ToString() << "\n";
    return s.code() == Status::Code::kInvalidArgument ? cli::kUsageError : 1;
  }
  return 0;
}

}  // namespace
}  // namespace vtim::inspect

int main(int argc, char** argv) { return vtim::inspect::Main(argc, argv); }
