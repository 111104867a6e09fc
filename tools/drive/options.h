// vtim-drive's command line: every option with its default, unit and bound. The
// grammar (--help, --version, unknown options, missing values) is vtim/cli's;
// ApplyOptions checks the values and names the option and its bound in its error; the checks that need the
// vehicle or the terrain (the torque limit, the turning radius, the extent) are in
// run.cc. Thread safety: plain data.
#pragma once

#include <map>
#include <string>

#include "vtim/cli/command_line.h"

#include "vtim/base/status.h"

namespace vtim::drive {

// The documented start on the demo terrain: a nearly level spot (slope under 0.2 %)
// on its CL soil, heading east.
constexpr double kDemoStartX = 84, kDemoStartY = 167, kDemoStartHeadingDeg = 0;

struct DriveOptions {
  std::string server = "127.0.0.1:50051";  // --server HOST:PORT
  std::string terrain = "demo";            // --terrain NAME
  std::string vehicle = "car";             // --vehicle car|truck|8x8|FILE.json
  std::string name;                        // --name: the session's name; "": "vtim-drive VEHICLE"
  double speed = 3.0;                      // --speed M/S, [0, 40]; 0 holds the vehicle braked
  bool torque_mode = false;                // --torque given
  double torque = 0;                       // --torque NM per driven wheel, within the vehicle's limit
  double duration = 0;                     // --duration S, simulated; 0: until the path ends
  double distance = 0;                     // --distance M driven; 0: until the path ends
  std::string path = "line:20";            // --path line:L | circle:R | eight:R
  std::string path_csv;                    // --path-csv FILE (x,y per line); overrides --path
  bool has_start = false;                  // --start given
  double start_x = kDemoStartX, start_y = kDemoStartY;  // --start X,Y,HEADING: world m
  double start_heading_deg = kDemoStartHeadingDeg;      // deg counter-clockwise from east
  int repeat = 1;                          // --repeat N, [1, 1000]
  std::string csv;                         // --csv FILE: one row per logged step
  int csv_every = 1;                       // --csv-every N: log every N-th step, [1, 1000000]
  bool quiet = false;                      // --quiet: no progress lines (the summary stays)
  double dt = 1e-3;                        // --dt S, [1e-4, 0.01]: the client's and the server's step
  bool unary = false;                      // --unary: StepWheels calls instead of one StreamWheels stream
  int tire_rings = 0, tire_elements = 0;   // --tire-grid RINGSxELEMENTS: a coarser or finer tire; 0: the vehicle's
  double connect_timeout_s = 5;            // s to wait for the server
  // Transport security (docs/API.md, "Security"): TLS when ca_file is given.
  std::string ca_file;                     // --ca FILE: PEM CA certificates that signed the server's
  std::string token;                       // --token TOKEN or the first line of --token-file FILE
  std::string client_cert_file;            // --client-cert FILE: PEM, for mutual TLS
  std::string client_key_file;             // --client-key FILE: its PEM private key
};

// The options of vtim-drive on `app`, all read as text (a flag as ""); kDescription
// and kFooter are the head and the foot of its help.
void AddOptions(CLI::App* app);
extern const char* const kDescription;
extern const char* const kFooter;

// Converts and checks the options given (cli::GivenOptions of that app). Errors read
// "--dt 0.5: must be a number in [0.0001, 0.01] s".
Status ApplyOptions(const std::map<std::string, std::string>& given, DriveOptions* out);

}  // namespace vtim::drive
