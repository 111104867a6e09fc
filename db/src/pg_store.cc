#include "pg_store.h"

#include <libpq-fe.h>
#include <unistd.h>

#include <pqxx/pqxx>

#include "pg_schema.h"
#include "pg_util.h"
#include "vtim/base/quote.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {
namespace {

using pg::Guarded;
using pg::Trim;
using pg::Tx;

// A libpq conninfo string of `uri`'s settings with dbname replaced (the maintenance
// database, to create the one the URI names); empty with *dbname empty where the URI
// names no database.
std::string MaintenanceConninfo(const std::string& uri, std::string* dbname) {
  dbname->clear();
  char* err = nullptr;
  PQconninfoOption* opts = PQconninfoParse(uri.c_str(), &err);
  if (!opts) {
    PQfreemem(err);
    return "";
  }
  std::string out;
  for (PQconninfoOption* o = opts; o->keyword; ++o) {
    if (!o->val) continue;
    std::string key = o->keyword, val = o->val;
    if (key == "dbname") {
      *dbname = val;
      continue;
    }
    std::string quoted = "'";
    for (char c : val) {
      if (c == '\'' || c == '\\') quoted += '\\';
      quoted += c;
    }
    out += key + "=" + quoted + "' ";
  }
  PQconninfoFree(opts);
  return dbname->empty() ? "" : out + "dbname='postgres'";
}

// libpqxx 6 opens a broken connection again by itself, losing what SET and the
// advisory lock gave the old one: a writer would write without its lock. The store's
// connections never come back; a store whose connection ended fails its calls.
void NeverReconnect(pqxx::connection_base* conn) {
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-declarations"
  conn->inhibit_reactivation(true);
#pragma GCC diagnostic pop
}

Status Connect(const std::string& uri, const std::string& name, bool create,
               std::unique_ptr<pqxx::connection>* out) {
  try {
    *out = std::make_unique<pqxx::connection>(uri);
    NeverReconnect(out->get());
    return Status::Ok();
  } catch (const pqxx::broken_connection& e) {
    const std::string why = Trim(e.what());
    if (why.find("does not exist") == std::string::npos || why.find("database") == std::string::npos) {
      return Status::IOError(name + ": cannot connect: " + why);
    }
    std::string dbname;
    const std::string maintenance = MaintenanceConninfo(uri, &dbname);
    if (!create || maintenance.empty()) return Status::NotFound(name + ": no such database (" + why + ")");
    Status made = Guarded(name + ": creating database " + dbname, [&]() -> Status {
      pqxx::connection admin(maintenance);
      pqxx::nontransaction n(admin);
      try {
        n.exec("CREATE DATABASE " + n.quote_name(dbname));
      } catch (const pqxx::sql_error& e) {
        if (e.sqlstate() != "42P04") throw;  // duplicate_database: made by someone else meanwhile
      }
      return Status::Ok();
    });
    VTIM_RETURN_IF_ERROR(made);
  } catch (const std::exception& e) {
    return Status::IOError(name + ": cannot connect: " + Trim(e.what()));
  }
  return Guarded(name + ": cannot connect", [&]() -> Status {
    *out = std::make_unique<pqxx::connection>(uri);
    NeverReconnect(out->get());
    return Status::Ok();
  });
}

std::string HostName() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0) return "unknown host";
  return host;
}

}  // namespace

PgStore::PgStore(std::unique_ptr<pqxx::connection> conn, std::string name, bool read_only)
    : conn_(std::move(conn)), name_(std::move(name)), read_only_(read_only) {}

PgStore::~PgStore() {
  std::lock_guard<std::mutex> lock(mu_);
  Guarded("closing", [&]() -> Status {
    if (tx_) tx_->abort();
    tx_.reset();
    // The lock would end with the connection, but the server ends a connection after
    // the client has gone: a writer opened right after this one could still find it.
    if (!read_only_ && conn_->is_open()) {
      pqxx::nontransaction n(*conn_);
      n.exec("SELECT pg_advisory_unlock_all()");  // the writer lock and every tile claimed
    }
    return Status::Ok();
  });
  tx_.reset();
  conn_.reset();  // the writer's advisory lock ends with the connection
}

StatusOr<std::unique_ptr<Store>> PgStore::Open(const std::string& uri, const StoreOptions& options) {
  if (options.read_only && options.create_if_missing) {
    return Status::InvalidArgument("a store cannot be both read-only and created");
  }
  const std::string name = RedactUriPassword(uri);
  std::unique_ptr<pqxx::connection> conn;
  VTIM_RETURN_IF_ERROR(Connect(uri, name, options.create_if_missing, &conn));
  std::unique_ptr<PgStore> store(new PgStore(std::move(conn), name, options.read_only));
  store->shared_writer_ = options.shared_writer && !options.read_only;
  std::lock_guard<std::mutex> lock(store->mu_);
  bool empty_schema = false;
  Status s = Guarded(name, [&]() -> Status {
    pqxx::nontransaction n(*store->conn_);
    n.exec("SET client_min_messages = warning");
    n.exec("SET application_name = " + n.quote("vtim pid " + std::to_string(getpid()) + " on " + HostName()));
    n.exec("SET lock_timeout = " + std::to_string(std::max(0, options.busy_timeout_ms)));
    if (options.read_only) n.exec("SET default_transaction_read_only = on");
    if (!options.read_only) {
      const pqxx::row got = n.exec_params1(store->shared_writer_ ? "SELECT pg_try_advisory_lock_shared($1)"
                                                                 : "SELECT pg_try_advisory_lock($1)",
                                           kWriterLockKey);
      if (!got[0].as<bool>()) {
        const pqxx::result holder = n.exec_params(
            "SELECT a.application_name, a.pid, coalesce(host(a.client_addr), 'a local socket'), "
            "to_char(a.backend_start AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS\"Z\"') "
            "FROM pg_locks l JOIN pg_stat_activity a ON a.pid = l.pid "
            "WHERE l.locktype = 'advisory' AND l.granted AND l.classid = 0 AND l.objid = $1 "
            "AND l.database = (SELECT oid FROM pg_database WHERE datname = current_database())",
            kWriterLockKey);
        std::string who = "another connection";
        if (!holder.empty()) {
          who = QuoteUserText(holder[0][0].c_str()) + " (PostgreSQL backend " + holder[0][1].c_str() + " from " +
                holder[0][2].c_str() + ", connected " + holder[0][3].c_str() + ")";
        }
        return Status::FailedPrecondition(name + ": another writer has this database: " + who +
                                          (store->shared_writer_
                                               ? " (not shared); stop it, or open this one read-only"
                                               : "; stop it, or open this one read-only"));
      }
    }
    const pqxx::row meta = n.exec1("SELECT to_regclass('meta') IS NOT NULL");
    if (!meta[0].as<bool>()) {
      const pqxx::row tables =
          n.exec1("SELECT count(*) FROM pg_catalog.pg_tables WHERE schemaname = current_schema()");
      if (tables[0].as<int64_t>() > 0) {
        return Status::FailedPrecondition(name + ": a PostgreSQL database, but not a vtim terrain database (schema " +
                                          std::string(n.exec1("SELECT current_schema()")[0].c_str()) +
                                          " holds other tables)");
      }
      empty_schema = true;
      store->schema_version_ = 0;
      return Status::Ok();
    }
    const pqxx::result v = n.exec("SELECT value FROM meta WHERE key = 'schema_version'");
    if (v.empty()) {
      return Status::FailedPrecondition(name +
                                        ": a PostgreSQL database, but not a vtim terrain database (no schema_version)");
    }
    store->schema_version_ = v[0][0].as<int>();
    return Status::Ok();
  });
  VTIM_RETURN_IF_ERROR(s);
  if (empty_schema && !options.create_if_missing) {
    // An empty database opened without create is no terrain database yet, as a
    // missing file is not; vtim-import's commands that make terrains give it tables.
    return Status::NotFound(name + ": the database holds no vtim terrain tables (make a terrain with vtim-import)");
  }
  if (store->schema_version_ > kSchemaVersion) {
    return Status::FailedPrecondition(name + ": schema version " + std::to_string(store->schema_version_) +
                                      " is newer than this build's " + std::to_string(kSchemaVersion));
  }
  const int target = options.target_schema_version > 0 ? options.target_schema_version : kSchemaVersion;
  if (store->schema_version_ < target) {
    if (options.read_only) {
      return Status::FailedPrecondition(name + ": schema version " + std::to_string(store->schema_version_) +
                                        " needs migration; open it writable once");
    }
    VTIM_RETURN_IF_ERROR(store->Migrate(target).WithContext(name));
  }
  if (store->shared_writer_) VTIM_RETURN_IF_ERROR(store->PrepareStepBlocks().WithContext(name));
  return std::unique_ptr<Store>(std::move(store));
}

Status PgStore::Migrate(int target) {
  while (schema_version_ < target) {
    const int next = schema_version_ + 1;
    const char* sql = pg_schema::MigrationSql(next);
    if (!sql) return Status::Internal("no migration to schema version " + std::to_string(next));
    Status s = Guarded("migration to schema version " + std::to_string(next), [&]() -> Status {
      pqxx::work w(*conn_);
      w.exec(sql);
      if (next == 2) {
        // Terrains made under version 1 get the default soil grid, profile and classes.
        for (const pqxx::row& r : w.exec("SELECT id FROM terrain ORDER BY id")) {
          VTIM_RETURN_IF_ERROR(pg::WriteDefaultSoil(w, r[0].as<int64_t>(), next));
        }
      }
      w.exec_params(
          "INSERT INTO meta(key, value) VALUES ('schema_version', $1) "
          "ON CONFLICT (key) DO UPDATE SET value = EXCLUDED.value",
          std::to_string(next));
      w.commit();
      return Status::Ok();
    });
    VTIM_RETURN_IF_ERROR(s);
    schema_version_ = next;
  }
  return Status::Ok();
}

StatusOr<std::pair<int32_t, int32_t>> PgStore::TileLockKey(const TileKey& key) {
  if (key.tx < 0 || key.tx > 65535 || key.ty < 0 || key.ty > 65535) {
    return Status::InvalidArgument("tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) +
                                   "): tiles owned by servers are numbered 0 to 65535 a side");
  }
  return std::make_pair(int32_t(key.terrain), int32_t((uint32_t(key.ty) << 16) | uint32_t(key.tx)));
}

Status PgStore::ClaimTile(const TileKey& key, std::string* owner) {
  if (owner) owner->clear();
  StatusOr<std::pair<int32_t, int32_t>> k = TileLockKey(key);
  if (!k.ok()) return k.status();
  std::lock_guard<std::mutex> lock(mu_);
  VTIM_RETURN_IF_ERROR(CheckWritableLocked());
  if (!shared_writer_ || claimed_.count({key.terrain, key.tx, key.ty})) return Status::Ok();
  const std::string tile = "tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) + ") of terrain #" +
                           std::to_string(key.terrain);
  std::string holder;
  Status s = Read("claiming a tile", [&](Tx& tx) -> Status {
    if (tx.exec_params1("SELECT pg_try_advisory_lock($1, $2)", k->first, k->second)[0].as<bool>()) {
      return Status::Ok();
    }
    // Who has it: the lock's holder and its application_name (a server's address).
    const pqxx::result r = tx.exec_params(
        "SELECT a.application_name, a.pid FROM pg_locks l JOIN pg_stat_activity a ON a.pid = l.pid "
        "WHERE l.locktype = 'advisory' AND l.granted AND l.objsubid = 2 AND l.classid = $1::oid "
        "AND l.objid = $2::oid AND l.database = (SELECT oid FROM pg_database WHERE datname = current_database())",
        std::to_string(uint32_t(k->first)), std::to_string(uint32_t(k->second)));
    holder = r.empty() ? std::string("another connection (gone meanwhile)")
                       : QuoteUserText(r[0][0].c_str()) + " (PostgreSQL backend " + r[0][1].c_str() + ")";
    if (owner) *owner = r.empty() ? std::string("another connection (gone meanwhile)") : std::string(r[0][0].c_str());
    return Status::FailedPrecondition(name_ + ": " + tile + " is owned by " + holder);
  });
  if (s.ok()) claimed_.insert({key.terrain, key.tx, key.ty});
  return s;
}

Status PgStore::ReleaseTile(const TileKey& key) {
  StatusOr<std::pair<int32_t, int32_t>> k = TileLockKey(key);
  if (!k.ok()) return k.status();
  std::lock_guard<std::mutex> lock(mu_);
  if (!claimed_.count({key.terrain, key.tx, key.ty})) return Status::Ok();
  Status s = Read("giving a tile back", [&](Tx& tx) -> Status {
    tx.exec_params("SELECT pg_advisory_unlock($1, $2)", k->first, k->second);
    return Status::Ok();
  });
  if (s.ok()) claimed_.erase({key.terrain, key.tx, key.ty});
  return s;
}

// Called before every step: it does not wait for mu_, which a checkpoint may hold.
Status PgStore::CheckWritable() {
  if (read_only_) return Status::FailedPrecondition(name_ + " is open read-only (as asked): writes are refused");
  if (connection_lost_.load(std::memory_order_acquire)) {
    std::lock_guard<std::mutex> lock(mu_);
    return CheckWritableLocked();
  }
  return Status::Ok();
}

Status PgStore::CheckWritableLocked() {
  if (read_only_) return Status::FailedPrecondition(name_ + " is open read-only (as asked): writes are refused");
  if (connection_lost_.load(std::memory_order_acquire) || !conn_->is_open()) {
    connection_lost_.store(true, std::memory_order_release);
    return Status::FailedPrecondition(name_ +
                                      ": the connection to PostgreSQL has ended, and with it this writer's lock; "
                                      "writes are refused (open the store again)");
  }
  return Status::Ok();
}

Status PgStore::BeginWrite() {
  std::lock_guard<std::mutex> lock(mu_);
  VTIM_RETURN_IF_ERROR(CheckWritableLocked());
  if (tx_) return Status::FailedPrecondition(name_ + ": a write transaction is already open");
  return Guarded(name_ + ": beginning a transaction", [&]() -> Status {
    tx_ = std::make_unique<pqxx::work>(*conn_);
    return Status::Ok();
  });
}

Status PgStore::Commit() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!tx_) return Status::FailedPrecondition(name_ + ": no write transaction is open");
  Status s = Guarded(name_ + ": committing", [&]() -> Status {
    tx_->commit();
    return Status::Ok();
  });
  tx_.reset();  // aborts it where the commit failed
  return s;
}

void PgStore::Rollback() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!tx_) return;
  Guarded(name_ + ": rolling back", [&]() -> Status {
    tx_->abort();
    return Status::Ok();
  });
  tx_.reset();
}

}  // namespace vtim
