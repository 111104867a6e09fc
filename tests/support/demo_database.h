// The built-in demo terrain in a new database file, for tests and benchmarks that
// need a real store to serve.
#pragma once

#include <string>

#include "demo_terrain.h"
#include "vtim/db/store.h"

namespace vtim::testing {

// Creates `path` with the demo terrain named "demo".
inline Status MakeDemoDatabase(const std::string& path) {
  StoreOptions o;
  o.create_if_missing = true;
  StatusOr<std::unique_ptr<Store>> store = Store::Open(path, o);
  if (!store.ok()) return store.status();
  std::string report;
  return tools::BuildDemoTerrain(store->get(), tools::kDemoTerrainName, &report);
}

}  // namespace vtim::testing
