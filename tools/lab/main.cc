// vtim-lab: the soil mechanics without a server, CSV in and out (SI units). vtim-lab --help
// and vtim-lab COMMAND --help list the options.
//   vtim-lab stress --loads L.csv --points P.csv [--soil CLASS] [--nu V]
//   vtim-lab node --soil CLASS --stress S.csv [--density RHO] [--thickness H] [--area A]
//   vtim-lab paper-table1 [--speeds 1.5,3,6]
//   vtim-lab paper-table2 [--out DIR] [--grid M] [--element M] [--hold S] [--dt S]
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>

#include "csv_table.h"
#include "experiments.h"
#include "png_image.h"
#include "vtim/cli/command_line.h"
#include "vtim/mechanics/compaction.h"
#include "vtim/mechanics/subsoil_stress.h"

namespace vtim::lab {
namespace {

using Args = std::map<std::string, std::string>;  // option without "--" -> value, as given

CLI::Option* Opt(CLI::App* c, const std::string& name, const std::string& value, const std::string& help) {
  return c->add_option("--" + name, help)->type_name(value);
}

// The commands and their options; the values are read back with cli::GivenOptions.
void AddCommands(CLI::App* app) {
  CLI::App* c = cli::AddCommand(app, "stress",
                                "prints x,y,depth,sigma_z (Pa) of the superposed loads at the points. v: --nu, else "
                                "the class's (Eq. 4 at its initial density), else 3 (Boussinesq).");
  Opt(c, "loads", "L.csv", "x,y,fz,fx,fy (N; fz > 0 presses down) [,area (m^2): integrated as a square]")->required();
  Opt(c, "points", "P.csv", "x,y,depth (m)")->required();
  Opt(c, "soil", "CLASS", "USCS class (GW, GP, ..., CH)");
  Opt(c, "nu", "V", "concentration factor, 3 to 10")->check(cli::Number(3, 10));

  c = cli::AddCommand(app, "node",
                      "one element under a stress history: prints t,sigma,density,displacement,energy,power");
  Opt(c, "soil", "CLASS", "USCS class (GW, GP, ..., CH)")->required();
  Opt(c, "stress", "S.csv", "t,sigma (s, Pa), linear between rows")->required();
  Opt(c, "density", "RHO", "initial dry density, kg/m^3 (default: the class's at unknown RCI)")
      ->check(cli::Positive("kg/m^3"));
  Opt(c, "thickness", "H", "element thickness, m (default 0.0254)")->check(cli::Positive("m"));
  Opt(c, "area", "A", "element area, m^2 (default 0.0508^2)")->check(cli::Positive("m^2"));

  c = cli::AddCommand(app, "paper-table1", "the paper's Table 1: one soil element under the wheels of a passing Stryker, at each speed");
  Opt(c, "speeds", "V,V,...", "travel speeds, m/s (default 1.5,3,6)");
  Opt(c, "tau-c", "S", "compression time tau_c, s (default 3)")->check(cli::Positive("s"));
  Opt(c, "depth", "M", "depth of the element below the surface, m (default 0.25)")->check(cli::Positive("m"));
  Opt(c, "front-share", "F", "share of the weight on the two front axles (default 0.6)")->check(cli::Positive());

  c = cli::AddCommand(app, "paper-table2",
                      "the paper's Table 2: a wheel pushed into the soil step by step; writes "
                      "DIR/table2-deformation.png, table2-energy.png and table2-maps.csv");
  Opt(c, "out", "DIR", "output folder (default lab-output)");
  Opt(c, "grid", "M", "soil column spacing, m (default 0.01016)")->check(cli::Positive("m"));
  Opt(c, "element", "M", "distance between tire elements, m (default 0.01016)")->check(cli::Positive("m"));
  Opt(c, "hold", "S", "time each push is held, s (default 0.5)")->check(cli::Positive("s"));
  Opt(c, "dt", "S", "soil step, s (default 0.05)")->check(cli::Positive("s"));
}

StatusOr<double> Number(const Args& a, const std::string& key, double fallback) {
  if (!a.count(key)) return fallback;
  char* end = nullptr;
  const double v = std::strtod(a.at(key).c_str(), &end);
  if (*end != '\0' || !std::isfinite(v)) return Status::InvalidArgument("--" + key + " '" + a.at(key) + "' is not a number");
  return v;
}

StatusOr<SoilParameters> Soil(const Args& a, bool required) {
  if (!a.count("soil")) {
    if (required) return Status::InvalidArgument("--soil CLASS is required (GW, GP, ..., CH)");
    SoilParameters p;
    p.concentration_mode = ConcentrationMode::kFixed;
    p.concentration_factor = 3.0;
    return p;
  }
  std::optional<Uscs> c = ParseUscs(a.at("soil"));
  if (!c || *c == Uscs::kNone) return Status::InvalidArgument("--soil '" + a.at("soil") + "' is not a USCS class");
  return DefaultSoilParameters(*c);
}

Status Stress(const Args& a, std::ostream& out) {
  if (!a.count("loads") || !a.count("points")) return Status::InvalidArgument("--loads and --points are required");
  StatusOr<CsvTable> loads = ReadCsv(a.at("loads"), {"x", "y", "fz", "fx", "fy"});
  if (!loads.ok()) return loads.status();
  StatusOr<CsvTable> points = ReadCsv(a.at("points"), {"x", "y", "depth"});
  if (!points.ok()) return points.status();
  StatusOr<SoilParameters> soil = Soil(a, false);
  if (!soil.ok()) return soil.status();
  const SoilConstants s = MakeSoilConstants(*soil);
  float v = ConcentrationFactor(s, InitialDensity(*soil, 0));
  if (a.count("nu")) {
    StatusOr<double> nu = Number(a, "nu", 3);
    if (!nu.ok()) return nu.status();
    if (!(*nu >= 3 && *nu <= 10)) return Status::InvalidArgument("--nu must be in [3, 10]");
    v = float(*nu);
  }
  const int ax = loads->Column("area");
  std::vector<SurfaceLoad> L;
  for (size_t i = 0; i < loads->rows.size(); ++i) {
    const auto& row = loads->rows[i];
    SurfaceLoad l;
    l.x = float(row[size_t(loads->Column("x"))]);
    l.y = float(row[size_t(loads->Column("y"))]);
    l.fz = float(row[size_t(loads->Column("fz"))]);
    l.fx = float(row[size_t(loads->Column("fx"))]);
    l.fy = float(row[size_t(loads->Column("fy"))]);
    l.area = ax >= 0 ? float(row[size_t(ax)]) : 0.0f;
    if (ax >= 0 && !(l.area > 0)) {
      return Status::InvalidArgument(loads->path + ":" + std::to_string(loads->lines[i]) + ": column " +
                                     std::to_string(ax + 1) + " (area) must be > 0");
    }
    L.push_back(l);
  }
  for (size_t i = 0; i < points->rows.size(); ++i) {
    const double depth = points->rows[i][size_t(points->Column("depth"))];
    if (!(depth > 0)) {
      return Status::InvalidArgument(points->path + ":" + std::to_string(points->lines[i]) + ": column " +
                                     std::to_string(points->Column("depth") + 1) + " (depth) must be > 0 m");
    }
  }
  std::ostringstream text;
  text << "x,y,depth,sigma_z\n" << std::setprecision(9);
  for (const auto& row : points->rows) {
    const float x = float(row[size_t(points->Column("x"))]), y = float(row[size_t(points->Column("y"))]);
    const float z = float(row[size_t(points->Column("depth"))]);
    double sigma = 0;
    for (const SurfaceLoad& l : L) {
      const float dx = x - l.x, dy = y - l.y;
      sigma += l.area > 0 ? LoadStress(l, v, dx, dy, z)
                          : FrohlichStress(v, l.fz, dx * dx + dy * dy, z) + CerrutiStress(v, l.fx, l.fy, dx, dy, z);
    }
    text << x << "," << y << "," << z << "," << sigma << "\n";
  }
  out << text.str();
  return Status::Ok();
}

Status Node(const Args& a, std::ostream& out) {
  if (!a.count("stress")) return Status::InvalidArgument("--stress S.csv is required");
  StatusOr<SoilParameters> soil = Soil(a, true);
  if (!soil.ok()) return soil.status();
  StatusOr<CsvTable> table = ReadCsv(a.at("stress"), {"t", "sigma"});
  if (!table.ok()) return table.status();
  const int tc = table->Column("t"), sc = table->Column("sigma");
  for (size_t i = 1; i < table->rows.size(); ++i) {
    if (!(table->rows[i][size_t(tc)] > table->rows[i - 1][size_t(tc)])) {
      return Status::InvalidArgument(table->path + ":" + std::to_string(table->lines[i]) + ": column " +
                                     std::to_string(tc + 1) + " (t) must increase");
    }
  }
  StatusOr<double> rho0 = Number(a, "density", InitialDensity(*soil, 0));
  StatusOr<double> h = Number(a, "thickness", 0.0254);
  StatusOr<double> area = Number(a, "area", 0.0508 * 0.0508);
  for (const auto* s : {&rho0, &h, &area}) {
    if (!s->ok()) return s->status();
    if (!(**s > 0)) return Status::InvalidArgument("--density, --thickness and --area must be > 0");
  }
  const SoilConstants s = MakeSoilConstants(*soil);
  SoilNode n = RestingNode(float(std::clamp(*rho0, soil->min_dry_density, soil->max_dry_density)));
  std::ostringstream text;
  text << "t,sigma,density,displacement,energy,power\n" << std::setprecision(9);
  double displacement = 0;
  for (size_t i = 0; i < table->rows.size(); ++i) {
    const double t = table->rows[i][size_t(tc)], sigma = table->rows[i][size_t(sc)];
    double power = 0;
    if (i > 0) {
      // Linear in time between rows, in steps of at most 1 ms.
      const double t0 = table->rows[i - 1][size_t(tc)], s0 = table->rows[i - 1][size_t(sc)];
      const int steps = std::max(1, int(std::ceil((t - t0) / 1e-3)));
      const double dt = (t - t0) / steps;
      double energy = 0;
      for (int k = 1; k <= steps; ++k) {
        const double sk = s0 + (sigma - s0) * (k - 0.5) / steps;
        const NodeStep st = UpdateSoilNode(s, float(*h), float(*area), float(sk), float(dt), &n);
        displacement += st.compression;
        energy += st.energy;
      }
      power = energy / (t - t0);
    }
    text << t << "," << sigma << "," << n.density << "," << displacement << "," << n.energy << "," << power << "\n";
  }
  out << text.str();
  return Status::Ok();
}

Status Table1(const Args& a, std::ostream& out) {
  std::vector<double> speeds = {1.5, 3.0, 6.0};
  if (a.count("speeds")) {
    speeds.clear();
    std::stringstream in(a.at("speeds"));
    std::string item;
    while (std::getline(in, item, ',')) {
      char* end = nullptr;
      const double v = std::strtod(item.c_str(), &end);
      if (*end != '\0' || !(v > 0 && v < 100)) return Status::InvalidArgument("--speeds: '" + item + "' is not a speed in (0, 100) m/s");
      speeds.push_back(v);
    }
  }
  StrykerOptions base;
  for (auto [key, field] : {std::pair{"tau-c", &base.soil.compression_time}, {"depth", &base.depth},
                            {"front-share", &base.front_share}}) {
    StatusOr<double> v = Number(a, key, *field);
    if (!v.ok()) return v.status();
    if (!(*v > 0)) return Status::InvalidArgument(std::string("--") + key + " must be > 0");
    *field = *v;
  }
  out << StrykerAssumptions(base);
  out << "Travel Speed [m/s],Total Element Vertical Displacement [cm],Total Energy [J],Peak Power [W],"
         "Energy of loads 1-2 [%]\n";
  for (double v : speeds) {
    StrykerOptions o = base;
    o.speed = v;
    const StrykerResult r = RunStrykerPasses(o);
    const double first_two = r.energy_per_load[0] + r.energy_per_load[1];
    out << std::fixed << std::setprecision(1) << v << "," << std::setprecision(6) << r.displacement * 100 << ","
        << r.energy << "," << r.peak_power << "," << std::setprecision(1) << 100 * first_two / r.energy << "\n";
  }
  return Status::Ok();
}

Status Table2(const Args& a, std::ostream& out) {
  PushDownOptions o;
  for (auto [key, field] : {std::pair{"grid", &o.grid}, {"element", &o.element}, {"hold", &o.hold}, {"dt", &o.dt}}) {
    StatusOr<double> v = Number(a, key, *field);
    if (!v.ok()) return v.status();
    if (!(*v > 0)) return Status::InvalidArgument(std::string("--") + key + " must be > 0");
    *field = *v;
  }
  const std::string dir = a.count("out") ? a.at("out") : "lab-output";
  std::filesystem::create_directories(dir);
  out << PushDownAssumptions(o);
  const PushDownResult r = RunWheelPushDown(o);
  constexpr double kLb = 4.4482216, kPsi = 6894.757, kLbIn = 0.11298483, kIn = 0.0254;
  out << "Step #,Max Tire Force [lb],Max subsoil node Stress [psi],Max Energy [lb-in],Max Deformation [in],"
         "Max Tire Force [N],Max Stress [Pa],Max Energy [J]\n";
  for (size_t n = 0; n < r.steps.size(); ++n) {
    const PushDownStep& s = r.steps[n];
    out << n << "," << std::setprecision(5) << s.tire_force / kLb << "," << s.max_stress / kPsi << ","
        << s.max_energy / kLbIn << "," << s.max_deformation / kIn << "," << s.tire_force << "," << s.max_stress
        << "," << s.max_energy << "\n";
  }
  // Maps: the deformation and energy of every column, as PNG and CSV.
  FieldImage def{r.nx, r.ny, r.deformation, 4}, en{r.nx, r.ny, r.energy, 4};
  const float dmax = *std::max_element(r.deformation.begin(), r.deformation.end());
  const float emax = *std::max_element(r.energy.begin(), r.energy.end());
  VTIM_RETURN_IF_ERROR(WriteFieldPng(dir + "/table2-deformation.png", def, 0.0f, dmax));
  VTIM_RETURN_IF_ERROR(WriteFieldPng(dir + "/table2-energy.png", en, 0.0f, emax));
  std::ofstream csv(dir + "/table2-maps.csv");
  csv << "x,y,deformation,energy\n" << std::setprecision(7);
  for (int j = 0; j < r.ny; ++j) {
    for (int i = 0; i < r.nx; ++i) {
      const size_t c = size_t(j) * size_t(r.nx) + size_t(i);
      csv << r.origin + i * r.spacing << "," << r.origin + j * r.spacing << "," << r.deformation[c] << ","
          << r.energy[c] << "\n";
    }
  }
  if (!csv) return Status::IOError(dir + "/table2-maps.csv: cannot write");
  out << "# deformed area " << r.rut_area << " m^2; area where the contact pressure alone exceeds the "
      << "preconsolidation stress " << r.direct_area << " m^2\n";
  out << "# final contact patch: " << 2 * r.contact_half_length << " m x " << 2 * r.contact_half_width
      << " m; maps (0 to " << dmax << " m, 0 to " << emax << " J per column) in " << dir
      << "/table2-deformation.png, table2-energy.png, table2-maps.csv\n";
  return Status::Ok();
}

}  // namespace
}  // namespace vtim::lab

// 0 done, 1 failed, 2 a bad command line (vtim/cli/command_line.h).
int main(int argc, char** argv) {
  using namespace vtim::lab;
  std::unique_ptr<CLI::App> app = vtim::cli::NewApp(
      "vtim-lab", "vtim-lab: the soil mechanics without a server, CSV in and out (SI units).",
      "Exit status: 0 done, 1 failed, 2 a bad command line.");
  app->require_subcommand(1);
  AddCommands(app.get());
  if (const int exit = vtim::cli::Parse(app.get(), argc, argv); exit >= 0) return exit;
  const CLI::App* chosen = app->get_subcommands().front();
  const std::string command = chosen->get_name();
  const Args args = vtim::cli::GivenOptions(*chosen);
  vtim::Status s;
  if (command == "stress") s = Stress(args, std::cout);
  else if (command == "node") s = Node(args, std::cout);
  else if (command == "paper-table1") s = Table1(args, std::cout);
  else s = Table2(args, std::cout);
  if (!s.ok()) {
    std::cerr << "vtim-lab " << command << ": " << s.ToString() << "\n";
    return 1;
  }
  return 0;
}
