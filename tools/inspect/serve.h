// The serve command: a live web view of a terrain database, read-only, over HTTP on a
// loopback address (cpp-httplib). It answers the page (serve_page.cc) and a small JSON
// API that reads what the other commands read (SoilView, ReadLayer, SampleProfile):
//   GET /api/terrains   terrains, their extent, layers, states (current and snapshots),
//                       soil version and the sessions the server recorded
//   GET /api/layer      a layer's raster over a box: terrain, layer, depth, snapshot,
//                       compare (a state subtracted), bbox, px, since (a version)
//   GET /api/profile    a cross-section: terrain, snapshot, from, to, step
// Errors are HTTP 400 (404 for an unknown terrain or snapshot) with {"error": "..."}
// naming the parameter and its bound. docs/TOOLS.md, "serve".
//
// Thread safety: requests run on the HTTP server's threads; every read of the store
// holds one mutex.
#pragma once

#include <ostream>

#include "args.h"
#include "vtim/db/store.h"

namespace vtim::inspect {

// At most this many pixels per /api/layer answer (the page asks for one per screen pixel).
constexpr int64_t kMaxWebPixels = 1 << 21;

// The HTML page (serve_page.cc).
extern const char* const kServePage;

// --listen HOST:PORT: HOST must be a loopback address (127.0.0.0/8, ::1, localhost); the
// page has no TLS or tokens. InvalidArgument naming --listen otherwise.
Status CheckLoopbackListen(const std::string& listen, std::string* host, int* port);

// Serves until SIGINT or SIGTERM; prints "serving http://HOST:PORT/ (read-only)" first.
Status Serve(Store* store, const Args& args, std::ostream& report);

}  // namespace vtim::inspect
