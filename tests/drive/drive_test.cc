// vtim-drive against a real vtim-server process on loopback over a demo database:
// the car settles to static equilibrium, follows a line at its speed, closes a
// circle, spends energy on the soil and logs it; two drives at once are two
// sessions; bad options are refused by name; a server with TLS and tokens is driven
// with them and refuses the drive without. The tests use the car at dt = 5 ms
// (10 ms on the circle) and coarser tire grids where the check is about the vehicle,
// not the tire: docs/TOOLS.md shows the client's poses converged at these steps.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "dynamics.h"
#include "report.h"
#include "support/demo_database.h"
#include "support/process.h"
#include "support/temp_dir.h"
#include "vehicle.h"
#include "vtim/mechanics/tire.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using drive::kGravity;
using testing::ChildProcess;
using testing::ServerProcess;
using testing::TempDir;

// The CSV as columns by name.
struct Csv {
  std::vector<std::string> header;
  std::map<std::string, std::vector<double>> column;
  size_t rows = 0;
  bool rectangular = true;  // every row has as many fields as the header
  const std::vector<double>& operator[](const std::string& name) const { return column.at(name); }
};

Csv ReadCsv(const std::string& file) {
  Csv c;
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line)) return c;
  std::stringstream h(line);
  for (std::string name; std::getline(h, name, ',');) c.header.push_back(name);
  while (std::getline(in, line)) {
    std::stringstream r(line);
    size_t i = 0;
    for (std::string v; std::getline(r, v, ','); ++i) {
      if (i < c.header.size()) c.column[c.header[i]].push_back(std::stod(v));
    }
    c.rectangular = c.rectangular && i == c.header.size();
    ++c.rows;
  }
  return c;
}

// A number printed after `label` in the summary ("steps        600 in ...").
double SummaryNumber(const std::string& out, const std::string& label) {
  const size_t at = out.find(label);
  if (at == std::string::npos) return NAN;
  return std::atof(out.c_str() + at + label.size());
}

class DriveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = dir_.File("demo.sqlite");
    ASSERT_TRUE(testing::MakeDemoDatabase(db_).ok());
    server_ = std::make_unique<ServerProcess>(VTIM_SERVER_BIN, std::vector<std::string>{
                                                                   "--db", db_, "--backend", "cpu",
                                                                   "--checkpoint-interval", "0"});
    ASSERT_FALSE(server_->address().empty()) << "vtim-server did not start";
    stub_ = v1::Terrain::NewStub(grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  }

  std::unique_ptr<ChildProcess> Start(std::vector<std::string> args, const std::string& tag) {
    args.insert(args.begin(), {VTIM_DRIVE_BIN, "--server", server_->address(), "--quiet"});
    return std::make_unique<ChildProcess>(args, dir_.path().string(), tag);
  }
  // Runs vtim-drive to its end; the exit status, stdout and stderr.
  int Drive(const std::vector<std::string>& args, std::string* out, std::string* err = nullptr) {
    auto p = Start(args, "drive" + std::to_string(++runs_));
    const int rc = p->Wait();
    *out = p->Stdout();
    if (err) *err = p->Stderr();
    return rc;
  }
  std::vector<double> Heights(const std::vector<double>& x, const std::vector<double>& y) {
    v1::QueryRequest q;
    q.set_terrain("demo");
    q.set_fields(v1::QUERY_FIELD_HEIGHT);
    for (size_t i = 0; i < x.size(); ++i) {
      q.add_x(x[i]);
      q.add_y(y[i]);
    }
    v1::QueryResponse r;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub_->Query(&ctx, q, &r).ok());
    return std::vector<double>(r.height().begin(), r.height().end());
  }
  v1::Stats Stats() {
    v1::Stats s;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub_->GetStats(&ctx, v1::GetStatsRequest(), &s).ok());
    return s;
  }

  TempDir dir_;
  std::string db_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
  int runs_ = 0;
};

// The passenger-car tire's flat-ground deflection under `load` N, from the continuum
// formula of docs/MODEL.md: F = rings k (N / 2 pi) (4/3) d^1.5 sqrt(2 / R).
double TireDeflection(double load) {
  const TireParameters t = PassengerCarTire();
  const double c = t.rings * t.radial_stiffness * (t.elements / (2 * M_PI)) * (4.0 / 3.0) * std::sqrt(2 / t.radius);
  return std::pow(load / c, 2.0 / 3.0);
}

TEST_F(DriveTest, CarAtRestSettlesToStaticEquilibrium) {
  // On a nearly level spot (slope under 0.1 %), dropped from just touching.
  const std::string csv = dir_.File("rest.csv");
  std::string out, err;
  ASSERT_EQ(Drive({"--vehicle", "car", "--speed", "0", "--duration", "1.75", "--dt", "0.005", "--start", "187,110,0",
                   "--csv", csv},
                  &out, &err),
            0)
      << out << err;
  const Csv c = ReadCsv(csv);
  ASSERT_EQ(c.rows, 350u);
  const drive::VehicleSpec car = drive::CarPreset();
  const size_t last = c.rows - 1, earlier = c.rows - 51;  // the last row and 0.25 s before it
  // It has stopped moving: the chassis within 0.5 mm over the last 0.25 s (it came
  // down 2 cm onto its tires; the ride motion has decayed to a tenth of a millimetre).
  for (size_t i = earlier; i <= last; ++i) EXPECT_NEAR(c["z"][i], c["z"][last], 5e-4) << "t = " << c["t"][i];
  // Sum of the spindle forces' z = m g (the vehicle's whole weight, wheels included).
  double sum_fz = 0;
  for (int k = 1; k <= 4; ++k) sum_fz += c["w" + std::to_string(k) + "_fz"][last];
  EXPECT_NEAR(sum_fz, car.mass * kGravity, 0.02 * car.mass * kGravity);
  // Each wheel centre is the tire's loaded radius above the deformed ground under it,
  // and its suspension carries the wheel's load less the wheel's weight.
  std::vector<double> x, y;
  for (int k = 1; k <= 4; ++k) {
    x.push_back(c["w" + std::to_string(k) + "_x"][last]);
    y.push_back(c["w" + std::to_string(k) + "_y"][last]);
  }
  const std::vector<double> ground = Heights(x, y);
  ASSERT_EQ(ground.size(), 4u);
  const std::vector<double> preload = drive::StaticSuspensionForces(car);
  const drive::Quat q = drive::FromEuler(c["roll"][last], c["pitch"][last], c["yaw"][last]);
  double chassis_z = 0;
  for (int k = 1; k <= 4; ++k) {
    const std::string w = "w" + std::to_string(k) + "_";
    const double fz = c[w + "fz"][last];
    EXPECT_GT(fz, 0.15 * car.mass * kGravity) << "wheel " << k << " carries its share";
    const double expected_z = ground[k - 1] + PassengerCarTire().radius - TireDeflection(fz);
    EXPECT_NEAR(c[w + "z"][last], expected_z, 2e-3) << "wheel " << k;
    EXPECT_GE(c[w + "sinkage"][last], 0.0);
    const double travel = (fz - car.wheel_mass * kGravity - preload[size_t(k - 1)]) / car.suspension_stiffness;
    EXPECT_NEAR(c[w + "travel"][last], travel, 1e-3) << "wheel " << k;
    drive::Vec3 mount = car.wheels[size_t(k - 1)].position;
    mount.z += travel;
    chassis_z += (expected_z - drive::Rotate(q, mount).z) / 4;
  }
  // The chassis sits where the wheels' heights and the static suspensions put it.
  EXPECT_NEAR(c["z"][last], chassis_z, 2e-3);
  // And it came down to it: it started with unloaded tires.
  EXPECT_GT(c["z"][0] - c["z"][last], 0.01);
}

TEST_F(DriveTest, ALineAtConstantSpeedReachesTheSpeedAndStaysOnTheLine) {
  const std::string csv = dir_.File("line.csv");
  std::string out, err;
  ASSERT_EQ(Drive({"--vehicle", "car", "--speed", "3", "--path", "line:40", "--duration", "3", "--dt", "0.005",
                   "--tire-grid", "10x60", "--start", "84,167,0", "--csv", csv},
                  &out, &err),
            0)
      << out << err;
  EXPECT_NE(out.find("done at --duration"), std::string::npos) << out;
  const Csv c = ReadCsv(csv);
  ASSERT_EQ(c.rows, 600u);
  double deviation = 0, heading = 0;
  for (size_t i = 0; i < c.rows; ++i) {
    deviation = std::max(deviation, std::fabs(c["y"][i] - 167.0));
    heading = std::max(heading, std::fabs(c["yaw"][i]));
    if (c["t"][i] >= 2.5) {
      EXPECT_NEAR(c["speed"][i], 3.0, 0.09) << "t = " << c["t"][i];
    }
  }
  EXPECT_LT(deviation, 0.1) << "m from the line y = 167";
  EXPECT_LT(heading, 2.0 * M_PI / 180);
  EXPECT_GT(c["x"][c.rows - 1] - 84.0, 6.0) << "it drove east";
}

TEST_F(DriveTest, ACirclePathEndsNearItsStart) {
  // One counter-clockwise loop of 4.5 m radius; its centre is 4.5 m north of the start.
  const std::string csv = dir_.File("circle.csv");
  std::string out, err;
  ASSERT_EQ(Drive({"--vehicle", "car", "--speed", "3", "--path", "circle:4.5", "--dt", "0.01", "--tire-grid", "8x48",
                   "--start", "84,167,0", "--csv", csv},
                  &out, &err),
            0)
      << out << err;
  EXPECT_NE(out.find("done at the path's end"), std::string::npos) << out;
  const Csv c = ReadCsv(csv);
  ASSERT_GT(c.rows, 500u);
  double farthest = 0, turned = 0;
  for (size_t i = 0; i < c.rows; ++i) {
    const double r = std::hypot(c["x"][i] - 84.0, c["y"][i] - 171.5);
    if (c["t"][i] > 2.0) {
      EXPECT_NEAR(r, 4.5, 0.6) << "t = " << c["t"][i];
    }
    farthest = std::max(farthest, std::hypot(c["x"][i] - 84.0, c["y"][i] - 167.0));
    if (i > 0) turned += std::remainder(c["yaw"][i] - c["yaw"][i - 1], 2 * M_PI);
  }
  EXPECT_GT(farthest, 8.0) << "it went round, not back";
  EXPECT_GT(turned, 1.6 * M_PI) << "rad turned left (a U-turn is pi)";
  const size_t last = c.rows - 1;
  EXPECT_LT(std::hypot(c["x"][last] - 84.0, c["y"][last] - 167.0), 0.5) << "m from the start";
}

TEST_F(DriveTest, SoilEnergyIsPositiveAndTheCsvHasOneRowPerLoggedStep) {
  const std::string csv = dir_.File("log.csv");
  std::string out, err;
  ASSERT_EQ(Drive({"--vehicle", "car", "--speed", "2", "--duration", "0.6", "--dt", "0.005", "--tire-grid", "10x60",
                   "--start", "60,40,0", "--csv", csv, "--csv-every", "3"},
                  &out, &err),
            0)
      << out << err;
  const double steps = SummaryNumber(out, "steps        ");
  ASSERT_EQ(steps, 120) << out;
  const Csv c = ReadCsv(csv);
  EXPECT_TRUE(c.rectangular);
  EXPECT_EQ(c.rows, 40u) << "every third of 120 steps";
  // The stated columns, in order, and the extra ones after each wheel's.
  const std::vector<std::string> stated{"t", "x", "y", "z", "roll", "pitch", "yaw", "speed"};
  ASSERT_GE(c.header.size(), stated.size() + 4 * 7);
  for (size_t i = 0; i < stated.size(); ++i) EXPECT_EQ(c.header[i], stated[i]);
  EXPECT_EQ(c.header, drive::CsvColumns(4));
  for (int k = 1; k <= 4; ++k) {
    for (const char* name : {"sinkage", "slip", "fx", "fy", "fz", "energy", "power"}) {
      EXPECT_TRUE(c.column.count("w" + std::to_string(k) + "_" + name)) << name;
    }
  }
  double energy = 0;
  for (size_t i = 0; i < c.rows; ++i) {
    EXPECT_NEAR(c["t"][i], 0.015 * double(i), 1e-9);
    for (int k = 1; k <= 4; ++k) {
      const std::string w = "w" + std::to_string(k) + "_";
      EXPECT_GE(c[w + "energy"][i], 0.0);
      EXPECT_NEAR(c[w + "power"][i] * 0.005, c[w + "energy"][i], 1e-6 + 1e-4 * c[w + "energy"][i]);
      energy += c[w + "energy"][i];
    }
  }
  EXPECT_GT(energy, 0.0) << "J spent on the soil in the logged steps";
  // The summary's total covers every step, so at least the logged third.
  const size_t at = out.find("soil energy  ");
  ASSERT_NE(at, std::string::npos);
  double total = std::atof(out.c_str() + at + 13);
  if (out.find(" kJ", at) < out.find('\n', at)) total *= 1e3;
  EXPECT_GT(total, energy * 0.999);
}

TEST_F(DriveTest, TwoDrivesAtOnceAreTwoSessionsOnOneServer) {
  const uint64_t steps_before = Stats().steps();
  auto a = Start({"--speed", "2", "--duration", "0.5", "--dt", "0.005", "--tire-grid", "10x60", "--start", "60,40,0"},
                 "a");
  auto b = Start({"--speed", "2", "--duration", "0.5", "--dt", "0.005", "--tire-grid", "10x60", "--start", "60,80,0",
                  "--unary"},
                 "b");
  uint32_t most = 0;
  while (a->Running() || b->Running()) {
    most = std::max(most, Stats().sessions());
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(a->Wait(), 0) << a->Stdout() << a->Stderr();
  ASSERT_EQ(b->Wait(), 0) << b->Stdout() << b->Stderr();
  EXPECT_EQ(most, 2u) << "both sessions open at once";
  EXPECT_EQ(Stats().sessions(), 0u) << "both closed";
  const std::string oa = a->Stdout(), ob = b->Stdout();
  const size_t sa = oa.find("session "), sb = ob.find("session ");
  ASSERT_NE(sa, std::string::npos);
  ASSERT_NE(sb, std::string::npos);
  EXPECT_NE(oa.substr(sa, 30), ob.substr(sb, 30)) << "two session ids";
  EXPECT_EQ(SummaryNumber(oa, "steps        "), 100);
  EXPECT_EQ(SummaryNumber(ob, "steps        "), 100);
  EXPECT_EQ(Stats().steps() - steps_before, 200u) << "the server applied both drives' steps";
}

TEST_F(DriveTest, BadOptionsAreRefusedNamingTheOptionAndItsBound) {
  const std::string bad_mass = dir_.File("mass.json"), bad_wheel = dir_.File("wheel.json"),
                    bad_tire = dir_.File("tire.json");
  std::ofstream(bad_mass) << R"({"base": "car", "mass": -5})";
  std::ofstream(bad_wheel) << R"({"base": "car", "wheels": [{"position": [1, 2]}]})";
  std::ofstream(bad_tire) << R"({"base": "car", "tire": {"rings": 300}})";
  struct Case {
    std::vector<std::string> args;
    int status;
    std::string words;
  };
  const Case cases[] = {
      {{"--dt", "0.5"}, 2, "--dt 0.5: must be a number in [0.0001, 0.01] s"},
      {{"--speed", "-1"}, 2, "--speed -1: must be a number in [0, 40] m/s"},
      {{"--repeat", "0"}, 2, "--repeat 0: must be an integer in [1, 1000]"},
      {{"--speed", "0"}, 2, "--speed 0: the vehicle stays where it is; give --duration S"},
      {{"--frobnicate", "1"}, 2, "unknown option '--frobnicate'"},
      {{"--start", "1,2"}, 2, "--start 1,2: must be X,Y,HEADING"},
      {{"--path", "square:3"}, 2, "--path 'square:3' is not line:LENGTH, circle:RADIUS or eight:RADIUS"},
      {{"--path", "circle:2"}, 2, "--path circle:2: the car turns no tighter than a radius of 3.9 m"},
      {{"--path", "line:1000"}, 2, "--path line:1000: the path comes within"},
      {{"--start", "500,10,0"}, 2, "--start 500,10: outside terrain 'demo', whose extent is x in [0, 400], y in [0, 300]"},
      {{"--torque", "5000"}, 2, "--torque 5000: must be within the car's torque limit, [-600, 600] N m"},
      {{"--vehicle", dir_.File("none.json")}, 2, "--vehicle " + dir_.File("none.json") + ": no such file (nor is it car"},
      {{"--vehicle", bad_mass}, 2, "mass must be in (0, 200000] kg"},
      {{"--vehicle", bad_wheel}, 2, "wheels[0].position: expected an array of 3 numbers"},
      // The server's refusals come back with their gRPC status and message.
      {{"--terrain", "mars"}, 1, "GetTerrainInfo: NOT_FOUND: no terrain named 'mars'"},
      {{"--vehicle", bad_tire}, 1, "OpenSession: INVALID_ARGUMENT: wheels[0].tire: rings must be in [1, 256]"},
  };
  for (const Case& k : cases) {
    std::string out, err;
    EXPECT_EQ(Drive(k.args, &out, &err), k.status) << k.args[0] << " " << k.args[1] << ": " << err;
    EXPECT_NE(err.find(k.words), std::string::npos) << "stderr: " << err << "\nexpected: " << k.words;
  }
  // Nothing listens on port 1.
  ChildProcess p({VTIM_DRIVE_BIN, "--server", "127.0.0.1:1"}, dir_.path().string(), "unreachable");
  EXPECT_EQ(p.Wait(), 1);
  EXPECT_NE(p.Stderr().find("cannot reach vtim-server at 127.0.0.1:1 (UNAVAILABLE"), std::string::npos) << p.Stderr();
  EXPECT_EQ(Stats().sessions(), 0u) << "no refused run left a session open";
  EXPECT_EQ(Stats().steps(), 0u) << "and none stepped";
}

// A server with TLS and tokens (docs/API.md, "Security"): certificates made by the
// openssl command at run time, a tokens file with a write and a read token.
TEST(DriveSecurity, DrivesAServerWithTlsAndTokensAndReportsItsRefusals) {
  TempDir dir;
  const std::string d = dir.path().string() + "/", db = d + "demo.sqlite";
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::ofstream(d + "server.ext") << "subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n";
  const std::string key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -noenc";
  for (const std::string& c :
       {"openssl req -x509 " + key + " -keyout " + d + "ca.key -out " + d + "ca.pem -days 2 -subj /CN=vtim-drive-ca",
        "openssl req " + key + " -keyout " + d + "server.key -out " + d + "server.csr -subj /CN=localhost",
        "openssl x509 -req -in " + d + "server.csr -CA " + d + "ca.pem -CAkey " + d + "ca.key -CAcreateserial -out " + d +
            "server.pem -days 2 -extfile " + d + "server.ext"}) {
    ASSERT_EQ(std::system((c + " >>" + d + "openssl.log 2>&1").c_str()), 0) << c;
  }
  const std::string write_token = "Dr1veWr1teT0ken5aQ9", read_token = "Dr1veRead0nly7kP3xZ";
  std::ofstream(d + "tokens.txt") << "write " << write_token << "\nread " << read_token << "\n";
  std::ofstream(d + "write-token.txt") << write_token << "\n";
  ServerProcess server(VTIM_SERVER_BIN, {"--db", db, "--backend", "cpu", "--checkpoint-interval", "0", "--tls-cert",
                                         d + "server.pem", "--tls-key", d + "server.key", "--tokens", d + "tokens.txt"});
  ASSERT_FALSE(server.address().empty()) << "vtim-server did not start with TLS";
  auto drive = [&](std::vector<std::string> extra, const std::string& tag, std::string* out, std::string* err) {
    std::vector<std::string> args{VTIM_DRIVE_BIN, "--server", server.address(), "--quiet", "--speed", "2",
                                  "--duration", "0.1", "--dt", "0.005", "--tire-grid", "10x60", "--start", "60,40,0"};
    args.insert(args.end(), extra.begin(), extra.end());
    ChildProcess p(args, dir.path().string(), tag);
    const int rc = p.Wait();
    *out = p.Stdout();
    *err = p.Stderr();
    return rc;
  };
  std::string out, err;
  EXPECT_EQ(drive({"--ca", d + "ca.pem", "--token-file", d + "write-token.txt"}, "good", &out, &err), 0) << err;
  EXPECT_EQ(SummaryNumber(out, "steps        "), 20) << out;
  EXPECT_EQ(drive({"--ca", d + "ca.pem"}, "no-token", &out, &err), 1);
  EXPECT_NE(err.find("GetTerrainInfo: UNAUTHENTICATED: this server needs a token"), std::string::npos) << err;
  EXPECT_EQ(drive({"--ca", d + "ca.pem", "--token", read_token}, "read-token", &out, &err), 1);
  EXPECT_NE(err.find("OpenSession: PERMISSION_DENIED: /vtim.v1.Terrain/OpenSession needs the write role"),
            std::string::npos)
      << err;
  EXPECT_EQ(drive({}, "plaintext", &out, &err), 1);
  EXPECT_NE(err.find("cannot reach vtim-server at " + server.address()), std::string::npos) << err;
  EXPECT_EQ(drive({"--token", write_token}, "token-without-tls", &out, &err), 2);
  EXPECT_NE(err.find("--token needs --ca FILE: tokens are sent over TLS only"), std::string::npos) << err;
  EXPECT_EQ(out.find(write_token), std::string::npos);
  EXPECT_EQ(err.find(write_token), std::string::npos) << "no token is printed";
}

// The vehicles' statics, without a server.
TEST(DriveVehicle, StaticSuspensionForcesCarryTheSprungWeightWithoutAMoment) {
  for (const drive::VehicleSpec& v : {drive::CarPreset(), drive::TruckPreset(), drive::EightByEightPreset()}) {
    ASSERT_TRUE(v.Validate().ok()) << v.name << ": " << v.Validate().message();
    const std::vector<double> f = drive::StaticSuspensionForces(v);
    ASSERT_EQ(f.size(), v.wheels.size());
    double sum = 0, mx = 0, my = 0;
    for (size_t i = 0; i < f.size(); ++i) {
      EXPECT_GT(f[i], 0) << v.name << " wheel " << i;
      sum += f[i];
      mx += f[i] * v.wheels[i].position.y;
      my += f[i] * v.wheels[i].position.x;
    }
    EXPECT_NEAR(sum, v.sprung_mass() * kGravity, 1e-6 * sum) << v.name;
    EXPECT_NEAR(mx, 0, 1e-6 * sum) << v.name;
    EXPECT_NEAR(my, 0, 1e-6 * sum) << v.name;
  }
  // The car: 60 % of the weight on the front axle (CG 1.08 m behind it, 2.7 m wheelbase).
  const std::vector<double> f = drive::StaticSuspensionForces(drive::CarPreset());
  EXPECT_NEAR((f[0] + f[1]) / (f[0] + f[1] + f[2] + f[3]), 0.6, 1e-9);
}

}  // namespace
}  // namespace vtim
