// Helpers of pg_store.cc and pg_rows.cc, private to db/: pqxx exceptions to Status,
// bytea parameters and fields, and PgStore's transaction templates.
#pragma once

#include <pqxx/pqxx>
#include <string>

#include "pg_store.h"

namespace vtim::pg {

using Tx = pqxx::transaction_base;

inline pqxx::binarystring Bytes(const std::string& s) { return pqxx::binarystring(s.data(), s.size()); }

inline std::string FieldBytes(const pqxx::field& f) {
  return f.is_null() ? std::string() : pqxx::binarystring(f).str();
}

// pqxx messages end in newlines and repeat "ERROR:  "; one line is enough.
inline std::string Trim(const char* what) {
  std::string m(what);
  if (m.rfind("ERROR:  ", 0) == 0) m = m.substr(8);
  while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
  for (char& c : m) {
    if (c == '\n') c = ' ';
  }
  return m;
}

// Runs f (returning Status); pqxx's exceptions become Status values prefixed with `context`.
template <typename F>
Status Guarded(const std::string& context, F&& f) {
  try {
    return f();
  } catch (const pqxx::broken_connection& e) {
    return Status::IOError(context + ": the connection to PostgreSQL failed: " + Trim(e.what()));
  } catch (const pqxx::unique_violation& e) {
    return Status::AlreadyExists(context + ": " + Trim(e.what()));
  } catch (const pqxx::integrity_constraint_violation& e) {
    return Status::InvalidArgument(context + ": " + Trim(e.what()));
  } catch (const pqxx::insufficient_privilege& e) {
    return Status::FailedPrecondition(context + ": " + Trim(e.what()));
  } catch (const pqxx::sql_error& e) {
    return Status::IOError(context + ": " + Trim(e.what()));
  } catch (const pqxx::failure& e) {
    return Status::IOError(context + ": " + Trim(e.what()));
  } catch (const std::exception& e) {
    return Status::Internal(context + ": " + Trim(e.what()));
  }
}

// The schema version that added the source's geometry (terrain.interpolation,
// edge_margin, filled_nodes and the filled_node table).
constexpr int kGeometrySchema = 7;
// The schema version that added the road_block table.
constexpr int kRoadSchema = 8;

// Inserts the default soil grid, layer profile and soil classes of a new terrain, in
// the columns of a database at schema_version (pg_rows.cc).
Status WriteDefaultSoil(Tx& tx, int64_t terrain, int schema_version);

}  // namespace vtim::pg

namespace vtim {

template <typename F>
Status PgStore::Atomically(const char* what, F&& body) {
  VTIM_RETURN_IF_ERROR(CheckWritableLocked());
  Status inner;
  Status s = pg::Guarded(name_ + ": " + what, [&]() -> Status {
    if (tx_) {
      pqxx::subtransaction sub(*tx_, "w");
      inner = body(static_cast<pg::Tx&>(sub));
      if (inner.ok()) {
        sub.commit();
      } else {
        sub.abort();
      }
      return Status::Ok();
    }
    pqxx::work w(*conn_);
    inner = body(static_cast<pg::Tx&>(w));
    if (inner.ok()) {
      w.commit();
    } else {
      w.abort();
    }
    return Status::Ok();
  });
  if (!s.ok() && !conn_->is_open()) connection_lost_.store(true, std::memory_order_release);
  VTIM_RETURN_IF_ERROR(s);
  return inner.WithContext(what);
}

template <typename F>
Status PgStore::Read(const char* what, F&& body) {
  Status inner;
  Status s = pg::Guarded(name_ + ": " + what, [&]() -> Status {
    if (tx_) {
      inner = body(static_cast<pg::Tx&>(*tx_));
    } else {
      pqxx::nontransaction n(*conn_);
      inner = body(static_cast<pg::Tx&>(n));
    }
    return Status::Ok();
  });
  if (!s.ok() && !conn_->is_open()) connection_lost_.store(true, std::memory_order_release);
  VTIM_RETURN_IF_ERROR(s);
  return inner;
}

}  // namespace vtim
