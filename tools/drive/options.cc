#include "options.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "vtim/cli/input_file.h"

namespace vtim::drive {

const char* const kDescription =
    "vtim-drive: a reference simulator client. It drives a vehicle along a path on a vtim-server\n"
    "terrain through the public gRPC API only.";
const char* const kFooter =
    "The run ends at the path's end (after --repeat), or at --duration or --distance, whichever\n"
    "comes first; SIGINT (Ctrl-C) or SIGTERM ends it after the present step. Exit status: 0 done,\n"
    "1 a server or run error, 2 a bad command line, 130 interrupted (the session is closed).";

void AddOptions(CLI::App* app) {
  struct Entry {
    const char* name;
    const char* value;  // nullptr: a flag
    const char* help;
  };
  static const Entry kEntries[] = {
      {"server", "HOST:PORT", "vtim-server to drive on (default 127.0.0.1:50051)"},
      {"terrain", "NAME", "terrain (default demo)"},
      {"vehicle", "V", "car (default), truck, 8x8, or a vehicle file FILE.json"},
      {"speed", "M/S", "target speed, 0 to 40 (default 3); 0 holds the vehicle braked"},
      {"torque", "NM", "a constant drive torque per driven wheel instead of --speed"},
      {"duration", "S", "stop after S simulated seconds"},
      {"distance", "M", "stop after M metres driven"},
      {"path", "SHAPE", "line:LENGTH (default line:20), circle:RADIUS, eight:RADIUS"},
      {"path-csv", "FILE", "waypoints, x,y (world m) per line, instead of --path"},
      {"start", "X,Y,HEADING",
       "start pose: world m, heading in degrees counter-clockwise from east (default 84,167,0 on the\n"
       "demo terrain; the extent's centre elsewhere)"},
      {"repeat", "N", "drive the path N times: laps of a loop, back and forth on an open path"},
      {"csv", "FILE", "log time, pose, speed and each wheel's outputs, one row per logged step"},
      {"csv-every", "N", "log every N-th step (default 1)"},
      {"dt", "S", "step, 0.0001 to 0.01 (default 0.001)"},
      {"unary", nullptr, "StepWheels calls instead of the StreamWheels stream"},
      {"tire-grid", "RxE", "the tire on R rings x E elements, stiffness scaled to keep its load curve"},
      {"name", "NAME", "the session's name (default \"vtim-drive VEHICLE\")"},
      {"quiet", nullptr, "no progress lines (the summary is still printed)"},
      {"ca", "FILE", "connect with TLS, trusting the CA certificates in FILE (PEM)"},
      {"token", "TOKEN", "send 'authorization: Bearer TOKEN' with every call (needs --ca)"},
      {"token-file", "FILE", "the token from the first line of FILE (ps does not show it)"},
      {"client-cert", "FILE", "a client certificate for mutual TLS (PEM), with --client-key FILE"},
      {"client-key", "FILE", "the client certificate's PEM private key"},
  };
  for (const Entry& e : kEntries) {
    const std::string name = std::string("--") + e.name;
    if (e.value) {
      app->add_option(name, e.help)->type_name(e.value);
    } else {
      app->add_flag(name, e.help);
    }
  }
}

namespace {

Status Bad(const std::string& option, const std::string& value, const std::string& why) {
  return Status::InvalidArgument(option + " " + value + ": " + why);
}

// An input file the run reads later, checked now so that one that is not there is
// said so before anything is reached: "--ca ca.pem: no such file".
Status Readable(const std::string& option, const std::string& file) {
  const std::string why = cli::WhyCannotRead(file);
  return why.empty() ? Status::Ok() : Status::NotFound(option + " " + why);
}

bool ToDouble(const std::string& text, double* out) {
  char* end = nullptr;
  *out = std::strtod(text.c_str(), &end);
  return !text.empty() && *end == '\0' && std::isfinite(*out);
}

Status Range(const std::string& option, const std::string& value, double lo, double hi, const char* unit,
             double* out) {
  double v = 0;
  if (!ToDouble(value, &v) || v < lo || v > hi) {
    std::ostringstream m;
    m << "must be a number in [" << lo << ", " << hi << "]" << (unit[0] ? " " : "") << unit;
    return Bad(option, value, m.str());
  }
  *out = v;
  return Status::Ok();
}

Status IntRange(const std::string& option, const std::string& value, long lo, long hi, int* out) {
  char* end = nullptr;
  const long v = std::strtol(value.c_str(), &end, 10);
  if (value.empty() || *end != '\0' || v < lo || v > hi) {
    return Bad(option, value, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  *out = int(v);
  return Status::Ok();
}

}  // namespace

Status ApplyOptions(const std::map<std::string, std::string>& given, DriveOptions* o) {
  bool speed_given = false;
  for (const auto& [key, v] : given) {
    const std::string a = "--" + key;
    if (a == "--quiet") {
      o->quiet = true;
    } else if (a == "--unary") {
      o->unary = true;
    } else if (a == "--server") {
      const size_t colon = v.rfind(':');
      int port = 0;
      if (colon == std::string::npos || colon == 0 || !IntRange(a, v.substr(colon + 1), 1, 65535, &port).ok()) {
        return Bad(a, v, "must be HOST:PORT with a port in [1, 65535]");
      }
      o->server = v;
    } else if (a == "--terrain") {
      if (v.empty()) return Bad(a, "''", "a terrain name is required");
      o->terrain = v;
    } else if (a == "--vehicle") {
      o->vehicle = v;
    } else if (a == "--name") {
      if (v.size() > 128) return Bad(a, v.substr(0, 20) + "...", "at most 128 characters (the server's limit)");
      o->name = v;
    } else if (a == "--speed") {
      VTIM_RETURN_IF_ERROR(Range(a, v, 0, 40, "m/s", &o->speed));
      speed_given = true;
    } else if (a == "--torque") {
      VTIM_RETURN_IF_ERROR(Range(a, v, -1e6, 1e6, "N m", &o->torque));
      o->torque_mode = true;
    } else if (a == "--duration") {
      VTIM_RETURN_IF_ERROR(Range(a, v, 1e-3, 1e6, "s", &o->duration));
    } else if (a == "--distance") {
      VTIM_RETURN_IF_ERROR(Range(a, v, 1e-3, 1e7, "m", &o->distance));
    } else if (a == "--path") {
      o->path = v;
    } else if (a == "--path-csv") {
      VTIM_RETURN_IF_ERROR(Readable(a, v));
      o->path_csv = v;
    } else if (a == "--start") {
      double x = 0, y = 0, h = 0;
      std::string sx, sy, sh;
      std::istringstream in(v);
      if (!std::getline(in, sx, ',') || !std::getline(in, sy, ',') || !std::getline(in, sh) || !ToDouble(sx, &x) ||
          !ToDouble(sy, &y) || !ToDouble(sh, &h) || std::fabs(h) > 360) {
        return Bad(a, v, "must be X,Y,HEADING: world m and degrees in [-360, 360]");
      }
      o->has_start = true;
      o->start_x = x;
      o->start_y = y;
      o->start_heading_deg = h;
    } else if (a == "--repeat") {
      VTIM_RETURN_IF_ERROR(IntRange(a, v, 1, 1000, &o->repeat));
    } else if (a == "--csv") {
      if (v.empty()) return Bad(a, "''", "a file name is required");
      o->csv = v;
    } else if (a == "--csv-every") {
      VTIM_RETURN_IF_ERROR(IntRange(a, v, 1, 1000000, &o->csv_every));
    } else if (a == "--dt") {
      VTIM_RETURN_IF_ERROR(Range(a, v, 1e-4, 0.01, "s", &o->dt));
    } else if (a == "--ca" || a == "--client-cert" || a == "--client-key") {
      if (v.empty()) return Bad(a, "''", "a file name is required");
      VTIM_RETURN_IF_ERROR(Readable(a, v));
      (a == "--ca" ? o->ca_file : a == "--client-cert" ? o->client_cert_file : o->client_key_file) = v;
    } else if (a == "--token") {
      if (v.empty()) return Bad(a, "''", "a token is required");
      o->token = v;
    } else if (a == "--token-file") {
      VTIM_RETURN_IF_ERROR(Readable(a, v));
      std::ifstream in(v);
      std::string line;
      if (!in || !std::getline(in, line)) return Bad(a, v, "cannot read the file's first line");
      const size_t b = line.find_first_not_of(" \t\r"), e = line.find_last_not_of(" \t\r");
      if (b == std::string::npos) return Bad(a, v, "the first line holds no token");
      o->token = line.substr(b, e - b + 1);
    } else if (a == "--tire-grid") {
      const size_t x = v.find('x');
      if (x == std::string::npos || !IntRange(a, v.substr(0, x), 1, 256, &o->tire_rings).ok() ||
          !IntRange(a, v.substr(x + 1), 8, 4096, &o->tire_elements).ok()) {
        return Bad(a, v, "must be RINGSxELEMENTS, rings in [1, 256], elements in [8, 4096]");
      }
    } else {
      return Status::InvalidArgument("unknown option '" + a + "'");
    }
  }
  if (o->torque_mode && speed_given) return Status::InvalidArgument("--speed and --torque: give one of them");
  if (!o->token.empty() && o->ca_file.empty()) {
    return Status::InvalidArgument("--token needs --ca FILE: tokens are sent over TLS only");
  }
  if (o->client_cert_file.empty() != o->client_key_file.empty() || (!o->client_cert_file.empty() && o->ca_file.empty())) {
    return Status::InvalidArgument("--client-cert and --client-key go together, and with --ca FILE");
  }
  if (!o->torque_mode && o->speed == 0 && o->duration == 0) {
    return Status::InvalidArgument("--speed 0: the vehicle stays where it is; give --duration S");
  }
  return Status::Ok();
}

}  // namespace vtim::drive
