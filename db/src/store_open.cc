// Store::Open: the backend a database name picks. A PostgreSQL URI goes to PgStore
// (where this build has it); anything else is an SQLite file path.
#include "vtim/db/store.h"

#include "sqlite_store.h"
#ifdef VTIM_HAVE_POSTGRES
#include "pg_store.h"
#endif

namespace vtim {

bool IsPostgresUri(const std::string& name) {
  return name.rfind("postgresql://", 0) == 0 || name.rfind("postgres://", 0) == 0;
}

std::string RedactUriPassword(const std::string& name) {
  if (!IsPostgresUri(name)) return name;
  std::string out = name;
  // userinfo: between "://" and the first '@' before the path.
  const size_t start = out.find("://") + 3;
  const size_t path = out.find_first_of("/?", start);
  const size_t at = out.rfind('@', path == std::string::npos ? std::string::npos : path);
  if (at != std::string::npos && at >= start) {
    const size_t colon = out.find(':', start);
    if (colon != std::string::npos && colon < at) out.erase(colon, at - colon);
  }
  // password=... among the query parameters.
  const size_t query = out.find('?');
  if (query != std::string::npos) {
    std::string kept;
    size_t i = query + 1;
    while (i <= out.size()) {
      size_t end = out.find('&', i);
      if (end == std::string::npos) end = out.size();
      const std::string param = out.substr(i, end - i);
      if (!param.empty() && param.rfind("password=", 0) != 0) kept += (kept.empty() ? "" : "&") + param;
      i = end + 1;
    }
    out = out.substr(0, query) + (kept.empty() ? "" : "?" + kept);
  }
  return out;
}

StatusOr<std::unique_ptr<Store>> Store::Open(const std::string& path, const StoreOptions& options) {
  if (IsPostgresUri(path)) {
#ifdef VTIM_HAVE_POSTGRES
    return PgStore::Open(path, options);
#else
    return Status::Unimplemented(RedactUriPassword(path) +
                                 ": this build has no PostgreSQL store (configure it where libpqxx-dev is installed)");
#endif
  }
  return SqliteStore::Open(path, options);
}

}  // namespace vtim
