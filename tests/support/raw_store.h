// RawStore: a terrain database read and written with plain SQL, beside vtim's Store,
// for tests that check what a crash left in the file or damage it on purpose: the
// integrity check, the durable step, every soil-tile row decoded, the snapshots, a
// blob changed by hand. Not thread-safe; one per test thread.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <vector>

#include "vtim/tile/tile_codec.h"

namespace vtim::testing {

class RawStore {
 public:
  explicit RawStore(const std::string& path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) error_ = Message();
    if (db_) sqlite3_busy_timeout(db_, 5000);
  }
  ~RawStore() { sqlite3_close(db_); }
  RawStore(const RawStore&) = delete;
  RawStore& operator=(const RawStore&) = delete;

  const std::string& error() const { return error_; }  // empty while every call succeeded

  // The rows of a query, each row's columns as text (NULL as "NULL").
  std::vector<std::vector<std::string>> Rows(const std::string& sql) {
    std::vector<std::vector<std::string>> out;
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
      error_ = sql + ": " + Message();
      return out;
    }
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
      std::vector<std::string> row;
      for (int c = 0; c < sqlite3_column_count(st); ++c) {
        const unsigned char* t = sqlite3_column_text(st, c);
        row.push_back(t ? reinterpret_cast<const char*>(t) : "NULL");
      }
      out.push_back(std::move(row));
    }
    if (rc != SQLITE_DONE) error_ = sql + ": " + Message();
    sqlite3_finalize(st);
    return out;
  }
  std::string Value(const std::string& sql) {
    auto rows = Rows(sql);
    return rows.empty() || rows[0].empty() ? std::string() : rows[0][0];
  }
  bool Exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      error_ = sql + ": " + (err ? err : "?");
      sqlite3_free(err);
      return false;
    }
    return true;
  }

  std::string IntegrityCheck() { return Value("PRAGMA integrity_check"); }
  uint64_t DurableStep() { return std::stoull("0" + Value("SELECT value FROM meta WHERE key = 'durable_step'")); }
  int64_t SoilVersion() { return std::stoll("0" + Value("SELECT soil_version FROM terrain WHERE name = 'demo'")); }

  struct SoilRow {
    int32_t tx = 0, ty = 0;
    int64_t version = 0;
    bool null_payload = false;
    std::string decode_error;  // empty when the payload decodes with a valid checksum
    int32_t columns = 0, layers = 0;
  };
  // Every row of soil_tile, its payload decoded against the row's own key.
  std::vector<SoilRow> SoilRows() {
    std::vector<SoilRow> out;
    sqlite3_stmt* st = nullptr;
    const char* sql = "SELECT terrain_id, tx, ty, version, payload FROM soil_tile ORDER BY terrain_id, ty, tx, version";
    if (sqlite3_prepare_v2(db_, sql, -1, &st, nullptr) != SQLITE_OK) {
      error_ = Message();
      return out;
    }
    while (sqlite3_step(st) == SQLITE_ROW) {
      SoilRow r;
      const TileKey key{uint32_t(sqlite3_column_int64(st, 0)), int32_t(sqlite3_column_int64(st, 1)),
                        int32_t(sqlite3_column_int64(st, 2))};
      r.tx = key.tx;
      r.ty = key.ty;
      r.version = sqlite3_column_int64(st, 3);
      r.null_payload = sqlite3_column_type(st, 4) == SQLITE_NULL;
      if (!r.null_payload) {
        const std::string_view blob(static_cast<const char*>(sqlite3_column_blob(st, 4)),
                                    size_t(sqlite3_column_bytes(st, 4)));
        SoilTile tile;
        Status d = DecodeSoilTile(blob, key, &tile);
        if (!d.ok()) r.decode_error = d.message();
        r.columns = tile.columns;
        r.layers = tile.layers;
      }
      out.push_back(r);
    }
    sqlite3_finalize(st);
    return out;
  }

  // Flips the bits of one byte of the present soil tile (tx, ty)'s blob, at `offset`
  // (past the 32-byte header: the checksum then fails).
  bool CorruptSoilTile(int32_t tx, int32_t ty, size_t offset = 4096) {
    const std::string where = " WHERE tx = " + std::to_string(tx) + " AND ty = " + std::to_string(ty) +
                              " AND version = (SELECT max(version) FROM soil_tile WHERE tx = " + std::to_string(tx) +
                              " AND ty = " + std::to_string(ty) + ")";
    std::string blob;
    {
      sqlite3_stmt* st = nullptr;
      sqlite3_prepare_v2(db_, ("SELECT payload FROM soil_tile" + where).c_str(), -1, &st, nullptr);
      if (sqlite3_step(st) == SQLITE_ROW) {
        blob.assign(static_cast<const char*>(sqlite3_column_blob(st, 0)), size_t(sqlite3_column_bytes(st, 0)));
      }
      sqlite3_finalize(st);
    }
    if (blob.size() <= offset) {
      error_ = "no soil tile to damage";
      return false;
    }
    blob[offset] = char(~blob[offset]);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db_, ("UPDATE soil_tile SET payload = ?" + where).c_str(), -1, &st, nullptr);
    sqlite3_bind_blob(st, 1, blob.data(), int(blob.size()), SQLITE_TRANSIENT);
    const bool ok = sqlite3_step(st) == SQLITE_DONE && sqlite3_changes(db_) == 1;
    sqlite3_finalize(st);
    if (!ok) error_ = "damaging soil tile: " + Message();
    return ok;
  }
  std::string SoilTileHex(int32_t tx, int32_t ty) {
    return Value("SELECT hex(payload) FROM soil_tile WHERE tx = " + std::to_string(tx) + " AND ty = " +
                 std::to_string(ty) + " ORDER BY version DESC LIMIT 1");
  }

 private:
  std::string Message() const { return db_ ? sqlite3_errmsg(db_) : "out of memory"; }
  sqlite3* db_ = nullptr;
  std::string error_;
};

}  // namespace vtim::testing
