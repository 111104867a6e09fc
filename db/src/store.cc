#include "sqlite_store.h"

#include "vtim/base/quote.h"
#include "vtim/db/soil_columns.h"

#include "store_checks.h"
#include "writer_lock.h"

#include <sqlite3.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "schema.h"
#include "sqlite_util.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {

using sqlite::Exec;
using sqlite::Stmt;

namespace {

// The schema version that added the source's geometry (terrain.interpolation,
// edge_margin, filled_nodes and the filled_node table).
constexpr int kGeometrySchema = 7;

// The schema version that added the road_block table (roads in their own frame).
constexpr int kRoadSchema = 8;

// The terrain.interpolation column's words (schema version 7).
const char* InterpolationName(BaseInterpolation i) {
  return i == BaseInterpolation::kBilinear ? "bilinear" : "bicubic";
}

// The soil_class columns of SoilParameters under a schema version (kSoilClassColumns), and
// as many ", ?" marks after the three key columns.
std::string SoilColumns(int schema_version) { return SoilClassColumnNames(schema_version); }

std::string SoilMarks(int schema_version) {
  std::string marks;
  for (int k = 0; k < SoilClassColumnCount(schema_version); ++k) marks += ", ?";
  return marks;
}

void BindSoil(Stmt& s, int first, const SoilParameters& p, int schema_version) {
  int i = first;
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version > schema_version) continue;
    if (c.integer) {
      s.Bind(i++, int64_t(c.get(p)));
    } else {
      s.Bind(i++, c.get(p));
    }
  }
}

SoilParameters ReadSoil(const Stmt& s, int first, int schema_version) {
  SoilParameters p;
  int i = first;
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version > schema_version) continue;
    c.set(&p, c.integer ? double(s.Int(i++)) : s.Double(i++));
  }
  return p;
}

std::string Quote(const std::string& s) { return QuoteUserText(s); }

// 0, or the errno of opening `path` for writing.
int OpenForWritingError(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return errno;
  ::close(fd);
  return 0;
}

// Why `path` cannot be written, e.g. "x.sqlite cannot be written (Permission denied)".
std::string WhyNotWritable(const std::string& path) {
  const int error = OpenForWritingError(path);
  return path + " cannot be written (" + (error ? std::strerror(error) : "SQLite opened it read-only") + ")";
}

// SQLite makes FILE-wal and FILE-shm with the mode the database file had then: a file
// opened while it was read-only leaves them read-only after it is made writable.
// Once the database can be written, they get its mode again (this process made them).
void MatchCompanionModes(const std::string& path) {
  struct stat db {};
  if (OpenForWritingError(path) != 0 || ::stat(path.c_str(), &db) != 0) return;
  for (const char* suffix : {"-wal", "-shm"}) {
    const std::string companion = path + suffix;
    struct stat c {};
    if (::stat(companion.c_str(), &c) == 0 && OpenForWritingError(companion) != 0) {
      ::chmod(companion.c_str(), db.st_mode & 07777);
    }
  }
}

// 0, or why SQLite cannot make FILE-wal and FILE-shm beside `path` (the errno of
// writing its folder: EACCES, EROFS for a read-only mount).
int FolderWriteError(const std::string& path) {
  std::filesystem::path folder = std::filesystem::path(path).parent_path();
  if (folder.empty()) folder = ".";
  return ::access(folder.c_str(), W_OK) == 0 ? 0 : errno;
}

std::string WhyFolderNotWritable(const std::string& path, int error) {
  std::filesystem::path folder = std::filesystem::path(path).parent_path();
  if (folder.empty()) folder = ".";
  return path + " cannot be written: its folder " + folder.string() + " cannot be written (" + std::strerror(error) +
         "), and SQLite keeps " + std::filesystem::path(path).filename().string() + "-wal and -shm there";
}

bool NonEmptyFile(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && st.st_size > 0;
}

// "file:PATH?immutable=1", PATH escaped as a URI path.
std::string ImmutableUri(const std::string& path) {
  std::string uri = "file:";
  for (char c : path) {
    if (c == '%' || c == '?' || c == '#') {
      static const char* hex = "0123456789ABCDEF";
      uri += '%';
      uri += hex[(unsigned char)c >> 4];
      uri += hex[(unsigned char)c & 15];
    } else {
      uri += c;
    }
  }
  return uri + "?immutable=1";
}

// Opens `path` for reading only. A WAL database needs FILE-shm to be read; where the
// folder cannot be written (a read-only folder or mount) and FILE-shm is not there,
// SQLite cannot make it, and the file is opened as immutable: nobody can write it
// then either (a writer needs FILE-wal in the same folder). Refused where FILE-wal
// holds commits that cannot be read without FILE-shm.
Status OpenForReading(const std::string& path, sqlite3** db) {
  *db = nullptr;
  int flags = SQLITE_OPEN_FULLMUTEX | SQLITE_OPEN_READONLY;
  std::string name = path;
  if (const int folder = FolderWriteError(path); folder != 0 && !std::filesystem::exists(path + "-shm")) {
    if (NonEmptyFile(path + "-wal")) {
      return Status::FailedPrecondition(path + "-wal holds writes that are not in " + path +
                                        " yet, and SQLite cannot read them without " + path +
                                        "-shm, which it cannot make: " + WhyFolderNotWritable(path, folder) +
                                        "; open it once where the folder can be written");
    }
    name = ImmutableUri(path);
    flags |= SQLITE_OPEN_URI;
  }
  if (sqlite3_open_v2(name.c_str(), db, flags, nullptr) != SQLITE_OK) {
    Status s = Status::IOError(path + ": cannot open: " + (*db ? sqlite3_errmsg(*db) : "out of memory"));
    sqlite3_close(*db);
    *db = nullptr;
    return s;
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<Store>> SqliteStore::Open(const std::string& path, const StoreOptions& options) {
  if (options.read_only && options.create_if_missing) {
    return Status::InvalidArgument("a store cannot be both read-only and created");
  }
  if (options.shared_writer) {
    return Status::InvalidArgument(path + ": an SQLite file has one writer; several servers share a PostgreSQL "
                                          "database (shared_writer)");
  }
  std::error_code ec;
  const bool exists = std::filesystem::exists(path, ec);
  if (!exists && !options.create_if_missing) return Status::NotFound(path + ": no such database file");
  std::unique_ptr<WriterLock> writer;
  if (!options.read_only) {
    StatusOr<std::unique_ptr<WriterLock>> lock = WriterLock::Acquire(path);
    if (!lock.ok()) return lock.status();
    writer = std::move(lock).value();
  }
  // A folder that cannot be written holds a file that cannot be written, whatever the
  // file's own mode: SQLite writes FILE-wal and FILE-shm beside it.
  const int folder_error = exists && !options.read_only ? FolderWriteError(path) : 0;
  sqlite3* db = nullptr;
  if (options.read_only || folder_error != 0) {
    VTIM_RETURN_IF_ERROR(OpenForReading(path, &db));
  } else if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_FULLMUTEX | SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                             nullptr) != SQLITE_OK) {
    Status s = Status::IOError(path + ": cannot open: " + (db ? sqlite3_errmsg(db) : "out of memory"));
    sqlite3_close(db);
    return s;
  }
  std::unique_ptr<SqliteStore> store(new SqliteStore(db, path, options.read_only));
  store->writer_lock_ = std::move(writer);
  store->busy_timeout_ms_ = options.busy_timeout_ms;
  // SQLite opens a file it may not write for reading only; say so, and why.
  const bool writable = options.read_only || (folder_error == 0 && sqlite3_db_readonly(db, "main") == 0);
  if (!writable) {
    store->not_writable_ = true;
    store->not_writable_reason_ = folder_error != 0 ? WhyFolderNotWritable(path, folder_error) : WhyNotWritable(path);
    store->writable_tried_ = std::chrono::steady_clock::now();
  }
  std::lock_guard<std::mutex> lock(store->mu_);
  {
    // Reading the schema version is the first read: a file that is not a database fails here.
    sqlite3_busy_timeout(db, options.busy_timeout_ms);
    sqlite3_extended_result_codes(db, 1);
    Stmt v(db, "PRAGMA user_version");
    if (!v.Step()) {
      Status s = v.status().ok() ? Status::Corruption("no user_version") : v.status();
      return s.WithContext(path);
    }
    store->schema_version_ = int(v.Int(0));
  }
  if (store->schema_version_ > kSchemaVersion) {
    return Status::FailedPrecondition(path + ": schema version " + std::to_string(store->schema_version_) +
                                      " is newer than this build's " + std::to_string(kSchemaVersion));
  }
  if (store->schema_version_ == 0) {
    // Version 0 is a new, empty file; an SQLite file of some other program is refused.
    Stmt t(db, "SELECT count(*) FROM sqlite_master");
    if (t.Step() && t.Int(0) > 0) {
      return Status::FailedPrecondition(path + ": an SQLite database, but not a vtim terrain database");
    }
    VTIM_RETURN_IF_ERROR(t.status().WithContext(path));
  }
  VTIM_RETURN_IF_ERROR(Configure(db, !options.read_only && writable, options.busy_timeout_ms).WithContext(path));
  const int target = options.target_schema_version > 0 ? options.target_schema_version : kSchemaVersion;
  if (store->schema_version_ < target) {
    if (options.read_only || !writable) {
      return Status::FailedPrecondition(path + ": schema version " + std::to_string(store->schema_version_) +
                                        " needs migration; open it writable once" +
                                        (writable ? "" : " (" + store->not_writable_reason_ + ")"));
    }
    VTIM_RETURN_IF_ERROR(store->Migrate(target).WithContext(path));
  }
  if (!options.read_only && writable) {
    // Tile reads on a connection of their own (WAL: they read the last commit while a
    // write is under way). Without one they share the writer's, as before.
    sqlite3* reader = nullptr;
    if (sqlite3_open_v2(path.c_str(), &reader, SQLITE_OPEN_FULLMUTEX | SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK &&
        Configure(reader, false, options.busy_timeout_ms).ok()) {
      store->reader_ = reader;
    } else {
      sqlite3_close(reader);
    }
  }
  return std::unique_ptr<Store>(std::move(store));
}

SqliteStore::SqliteStore(sqlite3* db, std::string path, bool read_only)
    : db_(db), path_(std::move(path)), read_only_(read_only) {}

SqliteStore::~SqliteStore() {
  sqlite3_close(reader_);  // first: the writer, closing last, folds the WAL into the file
  sqlite3_close(db_);
}

SqliteStore::Reading SqliteStore::ForReading() {
  if (reader_ && explicit_writes_.load(std::memory_order_acquire) == 0) return {std::unique_lock(read_mu_), reader_};
  return {std::unique_lock(mu_), db_};
}

Status SqliteStore::Migrate(int target) {
  while (schema_version_ < target) {
    const int next = schema_version_ + 1;
    const char* sql = schema::MigrationSql(next);
    if (!sql) return Status::Internal("no migration to schema version " + std::to_string(next));
    VTIM_RETURN_IF_ERROR(Exec(db_, "BEGIN IMMEDIATE"));
    Status s = Exec(db_, sql);
    if (s.ok() && next == 2) {
      // Terrains made under version 1 get the default soil grid, profile and classes.
      std::vector<uint32_t> ids;
      Stmt q(db_, "SELECT id FROM terrain ORDER BY id");
      while (q.Step()) ids.push_back(uint32_t(q.Int(0)));
      s = q.status();
      for (size_t i = 0; s.ok() && i < ids.size(); ++i) s = WriteDefaultSoil(ids[i], next);
    }
    if (s.ok()) s = Exec(db_, ("PRAGMA user_version = " + std::to_string(next)).c_str());
    if (s.ok() && next == 1) {
      s = Exec(db_, "INSERT INTO meta(key, value) VALUES ('application', 'vtim terrain database')");
    }
    if (s.ok()) s = Exec(db_, "COMMIT");
    if (!s.ok()) {
      Exec(db_, "ROLLBACK");
      return s.WithContext("migration to schema version " + std::to_string(next));
    }
    schema_version_ = next;
  }
  return Status::Ok();
}

Status SqliteStore::Configure(sqlite3* db, bool write, int busy_timeout_ms) {
  sqlite3_busy_timeout(db, busy_timeout_ms);
  sqlite3_extended_result_codes(db, 1);
  VTIM_RETURN_IF_ERROR(Exec(db, "PRAGMA foreign_keys = ON"));
  if (write) {
    VTIM_RETURN_IF_ERROR(Exec(db, "PRAGMA journal_mode = WAL"));
    VTIM_RETURN_IF_ERROR(Exec(db, "PRAGMA synchronous = FULL"));
  }
  return Status::Ok();
}

Status SqliteStore::CheckWritable() {
  if (read_only_) return Status::FailedPrecondition(path_ + " is open read-only (as asked): writes are refused");
  if (!not_writable_.load(std::memory_order_acquire)) return Status::Ok();
  std::lock_guard<std::mutex> lock(mu_);
  return CheckWritableLocked();
}

Status SqliteStore::CheckWritableLocked() {
  if (read_only_) return Status::FailedPrecondition(path_ + " is open read-only (as asked): writes are refused");
  if (!not_writable_.load(std::memory_order_acquire)) return Status::Ok();
  const auto now = std::chrono::steady_clock::now();
  if (now - writable_tried_ >= std::chrono::milliseconds(kWritableRetryMs) && sqlite3_get_autocommit(db_)) {
    writable_tried_ = now;
    if (const int folder = FolderWriteError(path_); folder != 0) {
      // Still no FILE-wal can be made: the read-only connection stays.
      not_writable_reason_ = WhyFolderNotWritable(path_, folder);
      return Status::FailedPrecondition(not_writable_reason_ + "; writes are refused until it can be written");
    }
    // Open the file again. The read-only connection goes first: SQLite shares one
    // WAL index per file in a process, and that one was opened read-only.
    sqlite3_close(db_);
    db_ = nullptr;
    MatchCompanionModes(path_);
    const int rc = sqlite3_open_v2(path_.c_str(), &db_, SQLITE_OPEN_FULLMUTEX | SQLITE_OPEN_READWRITE, nullptr);
    const bool writable = rc == SQLITE_OK && sqlite3_db_readonly(db_, "main") == 0;
    // Read-only again, it serves reads as before; a failed open leaves a handle whose
    // calls fail with the open's error.
    Status configured = Configure(db_, writable, busy_timeout_ms_);
    if (writable && configured.ok()) {
      not_writable_.store(false, std::memory_order_release);
      std::cerr << "vtim: " << path_ << " can be written again" << std::endl;
      return Status::Ok();
    }
    not_writable_reason_ = rc == SQLITE_OK ? WhyNotWritable(path_)
                                           : path_ + " cannot be opened again (" + sqlite3_errmsg(db_) + ")";
  }
  return Status::FailedPrecondition(not_writable_reason_ + "; writes are refused until it can be written");
}

template <typename F>
Status SqliteStore::Atomically(const char* name, F&& body) {
  VTIM_RETURN_IF_ERROR(CheckWritableLocked());
  const bool outer = sqlite3_get_autocommit(db_) != 0;
  VTIM_RETURN_IF_ERROR(Exec(db_, outer ? "BEGIN IMMEDIATE" : "SAVEPOINT w"));
  Status s = body();
  if (s.ok()) {
    s = Exec(db_, outer ? "COMMIT" : "RELEASE w");
    if (s.ok()) return s;
  }
  if (outer) {
    Exec(db_, "ROLLBACK");
  } else {
    Exec(db_, "ROLLBACK TO w");
    Exec(db_, "RELEASE w");
  }
  return s.WithContext(name);
}

Status SqliteStore::BeginWrite() {
  std::lock_guard<std::mutex> lock(mu_);
  VTIM_RETURN_IF_ERROR(CheckWritableLocked());
  VTIM_RETURN_IF_ERROR(Exec(db_, "BEGIN IMMEDIATE"));
  explicit_writes_.store(1, std::memory_order_release);
  return Status::Ok();
}

Status SqliteStore::Commit() {
  std::lock_guard<std::mutex> lock(mu_);
  Status s = Exec(db_, "COMMIT");
  if (!s.ok()) Exec(db_, "ROLLBACK");
  explicit_writes_.store(0, std::memory_order_release);
  return s;
}

void SqliteStore::Rollback() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!sqlite3_get_autocommit(db_)) Exec(db_, "ROLLBACK");
  explicit_writes_.store(0, std::memory_order_release);
}

Status SqliteStore::WriteDefaultSoil(uint32_t terrain, int schema_version) {
  {
    Stmt s(db_, "INSERT INTO soil_grid(terrain_id, spacing, columns_per_tile) VALUES (?, ?, ?)");
    s.Bind(1, int64_t(terrain)).Bind(2, kDefaultSoilGridSpacing).Bind(3, int64_t(kDefaultSoilColumnsPerTile));
    VTIM_RETURN_IF_ERROR(s.Run());
  }
  for (int i = 0; i < kDefaultLayerCount; ++i) {
    Stmt s(db_, "INSERT INTO soil_layer(terrain_id, layer, thickness) VALUES (?, ?, ?)");
    s.Bind(1, int64_t(terrain)).Bind(2, int64_t(i)).Bind(3, kDefaultLayerThickness);
    VTIM_RETURN_IF_ERROR(s.Run());
  }
  for (int c = 0; c < kUscsCount; ++c) {
    Stmt s(db_, ("INSERT INTO soil_class(terrain_id, uscs, code, " + SoilColumns(schema_version) +
                 ") VALUES (?, ?, ?" + SoilMarks(schema_version) + ")")
                    .c_str());
    const Uscs code = Uscs(c);
    s.Bind(1, int64_t(terrain)).Bind(2, int64_t(c)).Bind(3, c == 0 ? std::string_view("NONE") : UscsName(code));
    BindSoil(s, 4, DefaultSoilParameters(code), schema_version);
    VTIM_RETURN_IF_ERROR(s.Run());
  }
  return Status::Ok();
}

StatusOr<uint32_t> SqliteStore::CreateTerrain(TerrainInfo* info) {
  std::lock_guard<std::mutex> lock(mu_);
  const TerrainGrid& g = info->grid;
  VTIM_RETURN_IF_ERROR(CheckNewTerrain(*info));
  int64_t id = 0;
  Status s = Atomically("creating terrain", [&]() -> Status {
    {
      Stmt e(db_, "SELECT 1 FROM terrain WHERE name = ?");
      e.Bind(1, info->name);
      if (e.Step()) return Status::AlreadyExists("a terrain named '" + info->name + "' exists");
      VTIM_RETURN_IF_ERROR(e.status());
    }
    Stmt s(db_,
           "INSERT INTO terrain(name, crs, description, origin_x, origin_y, z_reference, spacing, nodes_x, nodes_y, "
           "tile_cells, min_height, max_height) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    s.Bind(1, info->name).Bind(2, info->crs).Bind(3, info->description).Bind(4, g.origin_x).Bind(5, g.origin_y);
    s.Bind(6, g.z_reference).Bind(7, g.spacing).Bind(8, int64_t(g.nodes_x)).Bind(9, int64_t(g.nodes_y));
    s.Bind(10, int64_t(g.tile_cells)).Bind(11, info->min_height).Bind(12, info->max_height);
    VTIM_RETURN_IF_ERROR(s.Run());
    id = sqlite3_last_insert_rowid(db_);
    // Under older schema versions (migration tests) the later tables do not exist yet.
    if (schema_version_ >= kGeometrySchema) {
      Stmt i(db_, "UPDATE terrain SET interpolation = ?, edge_margin = ?, filled_nodes = ? WHERE id = ?");
      i.Bind(1, std::string_view(InterpolationName(g.interpolation))).Bind(2, g.edge_margin);
      i.Bind(3, int64_t(info->filled_nodes)).Bind(4, id);
      VTIM_RETURN_IF_ERROR(i.Run());
    } else if (g.interpolation != BaseInterpolation::kBicubic || g.edge_margin != 0 || info->filled_nodes != 0) {
      return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                        " keeps only bicubic terrains without edge margin or filled nodes; "
                                        "version 7 is needed");
    }
    if (schema_version_ >= 3) {
      Stmt p(db_, "INSERT INTO snapshot(terrain_id, name, version) VALUES (?, ?, 0)");
      p.Bind(1, id).Bind(2, std::string_view(kPristineSnapshot));
      VTIM_RETURN_IF_ERROR(p.Run());
    }
    return schema_version_ >= 2 ? WriteDefaultSoil(uint32_t(id), schema_version_) : Status::Ok();
  });
  if (!s.ok()) return s;
  info->grid.terrain = uint32_t(id);
  info->soil_grid_spacing = kDefaultSoilGridSpacing;
  info->layer_thickness.assign(kDefaultLayerCount, kDefaultLayerThickness);
  return uint32_t(id);
}

Status SqliteStore::ReadTerrainLocked(uint32_t id, TerrainInfo* info) {
  Stmt s(db_,
         "SELECT name, crs, description, origin_x, origin_y, z_reference, spacing, nodes_x, nodes_y, tile_cells, "
         "min_height, max_height, (SELECT count(*) FROM nurbs_patch p WHERE p.terrain_id = t.id) "
         "FROM terrain t WHERE id = ?");
  s.Bind(1, int64_t(id));
  if (!s.Step()) {
    VTIM_RETURN_IF_ERROR(s.status());
    return Status::NotFound("no terrain with id " + std::to_string(id));
  }
  TerrainInfo t;
  t.grid.terrain = id;
  t.name = s.Text(0);
  t.crs = s.Text(1);
  t.description = s.Text(2);
  t.grid.origin_x = s.Double(3);
  t.grid.origin_y = s.Double(4);
  t.grid.z_reference = s.Double(5);
  t.grid.spacing = s.Double(6);
  t.grid.nodes_x = int32_t(s.Int(7));
  t.grid.nodes_y = int32_t(s.Int(8));
  t.grid.tile_cells = int32_t(s.Int(9));
  t.min_height = s.Double(10);
  t.max_height = s.Double(11);
  t.nurbs_patch_count = s.Int(12);
  if (schema_version_ >= kGeometrySchema) {
    Stmt i(db_, "SELECT interpolation, edge_margin, filled_nodes FROM terrain WHERE id = ?");
    i.Bind(1, int64_t(id));
    if (i.Step()) {
      const std::string name = i.Text(0);
      if (name == "bilinear") t.grid.interpolation = BaseInterpolation::kBilinear;
      else if (name != "bicubic") {
        return Status::Corruption("terrain " + std::to_string(id) + ": interpolation '" + name + "'");
      }
      t.grid.edge_margin = i.Double(1);
      t.filled_nodes = i.Int(2);
    }
    VTIM_RETURN_IF_ERROR(i.status());
  }
  if (schema_version_ >= 2) {
    Stmt g(db_, "SELECT spacing, columns_per_tile FROM soil_grid WHERE terrain_id = ?");
    g.Bind(1, int64_t(id));
    if (g.Step()) {
      t.soil_grid_spacing = g.Double(0);
      t.soil_columns_per_tile = int32_t(g.Int(1));
    }
    VTIM_RETURN_IF_ERROR(g.status());
    Stmt l(db_, "SELECT thickness FROM soil_layer WHERE terrain_id = ? ORDER BY layer");
    l.Bind(1, int64_t(id));
    while (l.Step()) t.layer_thickness.push_back(l.Double(0));
    VTIM_RETURN_IF_ERROR(l.status());
  }
  *info = std::move(t);
  return Status::Ok();
}

StatusOr<TerrainInfo> SqliteStore::GetTerrain(uint32_t id) {
  std::lock_guard<std::mutex> lock(mu_);
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(ReadTerrainLocked(id, &info));
  return info;
}

StatusOr<TerrainInfo> SqliteStore::FindTerrain(const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  Stmt s(db_, "SELECT id FROM terrain WHERE name = ?");
  s.Bind(1, name);
  if (!s.Step()) {
    VTIM_RETURN_IF_ERROR(s.status());
    return Status::NotFound("no terrain named " + QuoteUserText(name) + " in " + path_);
  }
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(ReadTerrainLocked(uint32_t(s.Int(0)), &info));
  return info;
}

Status SqliteStore::ListTerrains(std::vector<TerrainInfo>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  std::vector<uint32_t> ids;
  Stmt s(db_, "SELECT id FROM terrain ORDER BY id");
  while (s.Step()) ids.push_back(uint32_t(s.Int(0)));
  VTIM_RETURN_IF_ERROR(s.status());
  for (uint32_t id : ids) {
    TerrainInfo info;
    VTIM_RETURN_IF_ERROR(ReadTerrainLocked(id, &info));
    out->push_back(std::move(info));
  }
  return Status::Ok();
}

Status SqliteStore::SetHeightRange(uint32_t terrain, double min_height, double max_height) {
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("setting height range", [&]() -> Status {
    Stmt s(db_, "UPDATE terrain SET min_height = ?, max_height = ? WHERE id = ?");
    s.Bind(1, min_height).Bind(2, max_height).Bind(3, int64_t(terrain));
    return s.Run();
  });
}

std::string SqliteStore::TileName(const TileKey& key) { return TileName(db_, key); }

std::string SqliteStore::TileName(sqlite3* db, const TileKey& key) {
  std::string name = "#" + std::to_string(key.terrain);
  Stmt s(db, "SELECT name FROM terrain WHERE id = ?");
  s.Bind(1, int64_t(key.terrain));
  if (s.Step()) name = s.Text(0);
  return "terrain " + Quote(name) + " tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) + ")";
}

Status SqliteStore::PutSurfaceTile(const SurfaceTile& tile) {
  const std::string payload = EncodeSurfaceTile(tile);
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing surface tile", [&]() -> Status {
    Stmt s(db_, "INSERT OR REPLACE INTO surface_tile(terrain_id, tx, ty, payload) VALUES (?, ?, ?, ?)");
    s.Bind(1, int64_t(tile.key.terrain)).Bind(2, int64_t(tile.key.tx)).Bind(3, int64_t(tile.key.ty));
    s.BindBlob(4, payload);
    return s.Run();
  });
}

Status SqliteStore::ReadSurfaceTile(const TileKey& key, SurfaceTile* out) {
  Reading r = ForReading();
  Stmt s(r.db, "SELECT payload FROM surface_tile WHERE terrain_id = ? AND tx = ? AND ty = ?");
  s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty));
  if (!s.Step()) {
    VTIM_RETURN_IF_ERROR(s.status().WithContext(TileName(r.db, key)));
    return Status::NotFound(TileName(r.db, key) + " is not stored");
  }
  Status d = DecodeSurfaceTile(s.Blob(0), key, out);
  if (!d.ok()) return d.WithContext(TileName(r.db, key));
  return Status::Ok();
}

Status SqliteStore::PutFilledNodes(const TileKey& key, const std::vector<uint8_t>& bits) {
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < kGeometrySchema) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no filled nodes; version 7 is needed");
  }
  return Atomically("writing filled nodes", [&]() -> Status {
    Stmt s(db_, "INSERT OR REPLACE INTO filled_node(terrain_id, tx, ty, bits) VALUES (?, ?, ?, ?)");
    s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty));
    s.BindBlob(4, std::string_view(reinterpret_cast<const char*>(bits.data()), bits.size()));
    return s.Run();
  });
}

Status SqliteStore::ReadFilledNodes(const TileKey& key, std::vector<uint8_t>* bits) {
  bits->clear();
  Reading r = ForReading();
  if (schema_version_ < kGeometrySchema) return Status::Ok();
  Stmt s(r.db, "SELECT bits FROM filled_node WHERE terrain_id = ? AND tx = ? AND ty = ?");
  s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty));
  if (s.Step()) {
    const std::string_view b = s.Blob(0);
    bits->assign(b.begin(), b.end());
  }
  return s.status().WithContext(TileName(r.db, key));
}

Status SqliteStore::PutRoadBlock(const TileKey& key, const std::vector<float>& block) {
  VTIM_RETURN_IF_ERROR(ValidateRoadBlock(block).WithContext("road block of tile (" + std::to_string(key.tx) + ", " +
                                                            std::to_string(key.ty) + ")"));
  if (block.empty()) return Status::InvalidArgument("an empty road block is not stored");
  const std::string payload = EncodeRoadBlock(key, block);
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < kRoadSchema) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no road blocks; version 8 is needed");
  }
  return Atomically("writing road block", [&]() -> Status {
    Stmt s(db_, "INSERT OR REPLACE INTO road_block(terrain_id, tx, ty, payload) VALUES (?, ?, ?, ?)");
    s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty));
    s.BindBlob(4, payload);
    return s.Run();
  });
}

Status SqliteStore::ReadRoadBlock(const TileKey& key, std::vector<float>* block) {
  block->clear();
  Reading r = ForReading();
  if (schema_version_ < kRoadSchema) return Status::Ok();
  Stmt s(r.db, "SELECT payload FROM road_block WHERE terrain_id = ? AND tx = ? AND ty = ?");
  s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty));
  if (!s.Step()) return s.status().WithContext(TileName(r.db, key));
  Status d = DecodeRoadBlock(s.Blob(0), key, block);
  if (!d.ok()) return d.WithContext(TileName(r.db, key));
  return Status::Ok();
}

Status SqliteStore::AddNurbsPatch(uint32_t terrain, NurbsPatch* patch) {
  VTIM_RETURN_IF_ERROR(ValidateNurbsPatch(*patch));
  const std::string payload = EncodeNurbsPatch(*patch);
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("adding NURBS patch", [&]() -> Status {
    Stmt s(db_, "INSERT INTO nurbs_patch(terrain_id, payload) VALUES (?, ?)");
    s.Bind(1, int64_t(terrain)).BindBlob(2, payload);
    VTIM_RETURN_IF_ERROR(s.Run());
    patch->id = sqlite3_last_insert_rowid(db_);
    const NurbsPatchHeader& h = patch->header;
    Stmt r(db_, "INSERT INTO nurbs_patch_rtree(id, min_x, max_x, min_y, max_y) VALUES (?, ?, ?, ?, ?)");
    r.Bind(1, patch->id).Bind(2, double(h.x_min)).Bind(3, double(h.x_max)).Bind(4, double(h.y_min));
    r.Bind(5, double(h.y_max));
    return r.Run();
  });
}

Status SqliteStore::FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) {
  Reading r = ForReading();
  out->clear();
  Stmt s(r.db,
         "SELECT p.id, p.payload FROM nurbs_patch_rtree r JOIN nurbs_patch p ON p.id = r.id "
         "WHERE p.terrain_id = ? AND r.max_x >= ? AND r.min_x <= ? AND r.max_y >= ? AND r.min_y <= ? ORDER BY p.id");
  s.Bind(1, int64_t(terrain)).Bind(2, box.min_x).Bind(3, box.max_x).Bind(4, box.min_y).Bind(5, box.max_y);
  while (s.Step()) {
    NurbsPatch p;
    Status d = DecodeNurbsPatch(s.Blob(1), s.Int(0), &p);
    if (!d.ok()) {
      return d.WithContext("terrain #" + std::to_string(terrain) + " NURBS patch " + std::to_string(s.Int(0)));
    }
    out->push_back(std::move(p));
  }
  return s.status();
}

Status SqliteStore::ReadSoilTile(const TileKey& key, SoilTile* out) {
  Reading r = ForReading();
  Stmt s(r.db,
         "SELECT payload FROM soil_tile WHERE terrain_id = ?1 AND tx = ?2 AND ty = ?3 AND version <= "
         "(SELECT soil_version FROM terrain WHERE id = ?1) ORDER BY version DESC LIMIT 1");
  s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty));
  if (!s.Step() || s.Blob(0).empty()) {
    VTIM_RETURN_IF_ERROR(s.status());
    return Status::NotFound("no soil state at " + TileName(r.db, key));
  }
  Status d = DecodeSoilTile(s.Blob(0), key, out);
  if (!d.ok()) return d.WithContext("soil state of " + TileName(r.db, key));
  return Status::Ok();
}

Status SqliteStore::WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                             const std::vector<StepTag>& tags) {
  std::vector<std::string> payloads;
  payloads.reserve(tiles.size());
  for (const SoilTile* t : tiles) payloads.push_back(EncodeSoilTile(*t));
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing soil tiles", [&]() -> Status {
    for (size_t i = 0; i < tiles.size(); ++i) {
      Stmt s(db_,
             "INSERT OR REPLACE INTO soil_tile(terrain_id, tx, ty, version, payload) "
             "SELECT ?1, ?2, ?3, soil_version, ?4 FROM terrain WHERE id = ?1");
      s.Bind(1, int64_t(tiles[i]->key.terrain)).Bind(2, int64_t(tiles[i]->key.tx)).Bind(3, int64_t(tiles[i]->key.ty));
      s.BindBlob(4, payloads[i]);
      VTIM_RETURN_IF_ERROR(s.Run());
      if (sqlite3_changes(db_) != 1) return Status::NotFound("no terrain with id " + std::to_string(tiles[i]->key.terrain));
    }
    // The sessions' numbered steps that state holds.
    if (!tags.empty() && schema_version_ < 5) {
      return Status::FailedPrecondition(path_ + ": schema version " + std::to_string(schema_version_) +
                                        " has no step_tag table");
    }
    for (const StepTag& t : tags) {
      Stmt g(db_, "INSERT OR REPLACE INTO step_tag(session, sequence, step) VALUES (?, ?, ?)");
      g.Bind(1, t.session).Bind(2, int64_t(t.sequence)).Bind(3, int64_t(t.step));
      VTIM_RETURN_IF_ERROR(g.Run().WithContext("step tag of session '" + t.session + "'"));
    }
    // The step the tiles are the state after, committed with them.
    Stmt d(db_, "INSERT OR REPLACE INTO meta(key, value) VALUES ('durable_step', ?)");
    d.Bind(1, std::to_string(durable_step));
    return d.Run();
  });
}

StatusOr<StepTag> SqliteStore::LastStepTag(const std::string& session) {
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < 5) return Status::NotFound("no numbered steps in schema version " + std::to_string(schema_version_));
  Stmt s(db_, "SELECT sequence, step FROM step_tag WHERE session = ?");
  s.Bind(1, session);
  if (!s.Step()) {
    VTIM_RETURN_IF_ERROR(s.status().WithContext(path_));
    return Status::NotFound("no numbered step of this session in " + path_);
  }
  StepTag t;
  t.session = session;
  t.sequence = uint64_t(s.Int(0));
  t.step = uint64_t(s.Int(1));
  return t;
}

StatusOr<uint64_t> SqliteStore::DurableStep() {
  std::lock_guard<std::mutex> lock(mu_);
  Stmt s(db_, "SELECT value FROM meta WHERE key = 'durable_step'");
  if (!s.Step()) {
    VTIM_RETURN_IF_ERROR(s.status().WithContext(path_));
    return uint64_t(0);
  }
  const std::string text = s.Text(0);
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || text[0] == '-') {
    return Status::Corruption(path_ + ": meta row durable_step is '" + text.substr(0, 40) + "', not a step number");
  }
  return uint64_t(v);
}

Status SqliteStore::CreateSnapshot(uint32_t terrain, const std::string& name) {
  if (name.empty() || name.size() > 128) return Status::InvalidArgument("name: 1 to 128 characters");
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("creating snapshot", [&]() -> Status {
    Stmt e(db_, "SELECT 1 FROM snapshot WHERE terrain_id = ? AND name = ?");
    e.Bind(1, int64_t(terrain)).Bind(2, name);
    if (e.Step()) return Status::AlreadyExists("a snapshot named " + QuoteUserText(name) + " exists");
    VTIM_RETURN_IF_ERROR(e.status());
    Stmt s(db_, "INSERT INTO snapshot(terrain_id, name, version) SELECT id, ?2, soil_version FROM terrain WHERE id = ?1");
    s.Bind(1, int64_t(terrain)).Bind(2, name);
    VTIM_RETURN_IF_ERROR(s.Run());
    if (sqlite3_changes(db_) != 1) return Status::NotFound("no terrain with id " + std::to_string(terrain));
    Stmt v(db_, "UPDATE terrain SET soil_version = soil_version + 1 WHERE id = ?");
    v.Bind(1, int64_t(terrain));
    return v.Run();
  });
}

Status SqliteStore::ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  Stmt s(db_, "SELECT name, version, created_utc FROM snapshot WHERE terrain_id = ? ORDER BY version, name");
  s.Bind(1, int64_t(terrain));
  while (s.Step()) out->push_back(SnapshotInfo{s.Text(0), s.Int(1), s.Text(2)});
  return s.status();
}

Status SqliteStore::ResetToSnapshot(uint32_t terrain, const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("resetting to snapshot", [&]() -> Status {
    Stmt f(db_, "SELECT version FROM snapshot WHERE terrain_id = ? AND name = ?");
    f.Bind(1, int64_t(terrain)).Bind(2, name);
    if (!f.Step()) {
      VTIM_RETURN_IF_ERROR(f.status());
      return Status::NotFound("no snapshot named " + QuoteUserText(name));
    }
    const int64_t at = f.Int(0);
    // A new version: every tile changed since the snapshot gets the snapshot's payload
    // (NULL where it had no state then); the other tiles are already the snapshot's.
    Stmt v(db_, "UPDATE terrain SET soil_version = soil_version + 1 WHERE id = ?");
    v.Bind(1, int64_t(terrain));
    VTIM_RETURN_IF_ERROR(v.Run());
    Stmt c(db_,
           "INSERT OR REPLACE INTO soil_tile(terrain_id, tx, ty, version, payload) "
           "SELECT ?1, t.tx, t.ty, (SELECT soil_version FROM terrain WHERE id = ?1), "
           "  (SELECT o.payload FROM soil_tile o WHERE o.terrain_id = ?1 AND o.tx = t.tx AND o.ty = t.ty "
           "   AND o.version <= ?2 ORDER BY o.version DESC LIMIT 1) "
           "FROM (SELECT DISTINCT tx, ty FROM soil_tile WHERE terrain_id = ?1 AND version > ?2) t");
    c.Bind(1, int64_t(terrain)).Bind(2, at);
    return c.Run();
  });
}

Status SqliteStore::ReadSoilClasses(uint32_t terrain, std::vector<SoilParameters>* out) {
  out->clear();
  for (int c = 0; c < kUscsCount; ++c) out->push_back(DefaultSoilParameters(Uscs(c)));
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < 2) return Status::Ok();
  Stmt s(db_, ("SELECT uscs, " + SoilColumns(schema_version_) + " FROM soil_class WHERE terrain_id = ?").c_str());
  s.Bind(1, int64_t(terrain));
  while (s.Step()) {
    const int64_t code = s.Int(0);
    if (code >= 0 && code < kUscsCount) (*out)[size_t(code)] = ReadSoil(s, 1, schema_version_);
  }
  return s.status();
}

Status SqliteStore::SetSoilGrid(uint32_t terrain, double spacing, const std::vector<double>& layers) {
  VTIM_RETURN_IF_ERROR(CheckSoilGrid(spacing, layers));
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("setting soil grid", [&]() -> Status {
    Stmt c(db_, "SELECT count(*) FROM soil_tile WHERE terrain_id = ?");
    c.Bind(1, int64_t(terrain));
    if (c.Step() && c.Int(0) > 0) {
      return Status::FailedPrecondition("the terrain already has soil state; its grid cannot change");
    }
    VTIM_RETURN_IF_ERROR(c.status());
    Stmt g(db_, "UPDATE soil_grid SET spacing = ? WHERE terrain_id = ?");
    g.Bind(1, spacing).Bind(2, int64_t(terrain));
    VTIM_RETURN_IF_ERROR(g.Run());
    if (sqlite3_changes(db_) != 1) return Status::NotFound("no terrain with id " + std::to_string(terrain));
    Stmt d(db_, "DELETE FROM soil_layer WHERE terrain_id = ?");
    d.Bind(1, int64_t(terrain));
    VTIM_RETURN_IF_ERROR(d.Run());
    for (size_t i = 0; i < layers.size(); ++i) {
      Stmt s(db_, "INSERT INTO soil_layer(terrain_id, layer, thickness) VALUES (?, ?, ?)");
      s.Bind(1, int64_t(terrain)).Bind(2, int64_t(i)).Bind(3, layers[i]);
      VTIM_RETURN_IF_ERROR(s.Run());
    }
    return Status::Ok();
  });
}

Status SqliteStore::PutSoilClass(uint32_t terrain, Uscs code, const SoilParameters& params) {
  VTIM_RETURN_IF_ERROR(params.Validate().WithContext(std::string("soil class ") + std::string(UscsName(code))));
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing soil class", [&]() -> Status {
    if (const SoilClassColumn* c = UnstorableSoilField(params, schema_version_)) {
      return Status::FailedPrecondition("soil class " + std::string(UscsName(code)) + ": " + c->name +
                                        " needs schema version " + std::to_string(c->schema_version) +
                                        ", the file has " + std::to_string(schema_version_));
    }
    Stmt s(db_, ("INSERT OR REPLACE INTO soil_class(terrain_id, uscs, code, " + SoilColumns(schema_version_) +
                 ") VALUES (?, ?, ?" + SoilMarks(schema_version_) + ")")
                    .c_str());
    s.Bind(1, int64_t(terrain)).Bind(2, int64_t(code)).Bind(3, code == Uscs::kNone ? "NONE" : UscsName(code));
    BindSoil(s, 4, params, schema_version_);
    return s.Run();
  });
}

StatusOr<SoilParameters> SqliteStore::GetSoilClass(uint32_t terrain, Uscs code) {
  std::lock_guard<std::mutex> lock(mu_);
  Stmt s(db_, ("SELECT " + SoilColumns(schema_version_) + " FROM soil_class WHERE terrain_id = ? AND uscs = ?").c_str());
  s.Bind(1, int64_t(terrain)).Bind(2, int64_t(code));
  if (!s.Step()) {
    VTIM_RETURN_IF_ERROR(s.status());
    return Status::NotFound("no soil class " + std::string(UscsName(code)) + " for terrain #" + std::to_string(terrain));
  }
  return ReadSoil(s, 0, schema_version_);
}

StatusOr<int64_t> SqliteStore::SoilVersion(uint32_t terrain, const std::string& snapshot) {
  std::lock_guard<std::mutex> lock(mu_);
  if (snapshot == kCurrentState) {
    Stmt s(db_, "SELECT soil_version FROM terrain WHERE id = ?");
    s.Bind(1, int64_t(terrain));
    if (s.Step()) return s.Int(0);
    VTIM_RETURN_IF_ERROR(s.status());
    return Status::NotFound("no terrain with id " + std::to_string(terrain));
  }
  Stmt s(db_, "SELECT version FROM snapshot WHERE terrain_id = ? AND name = ?");
  s.Bind(1, int64_t(terrain)).Bind(2, snapshot);
  if (s.Step()) return s.Int(0);
  VTIM_RETURN_IF_ERROR(s.status());
  return Status::NotFound("no snapshot named " + QuoteUserText(snapshot));
}

Status SqliteStore::ListSoilTiles(uint32_t terrain, int64_t version, std::vector<TileKey>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  Stmt s(db_,
         "SELECT o.tx, o.ty FROM soil_tile o WHERE o.terrain_id = ?1 AND o.payload IS NOT NULL AND o.version = "
         "(SELECT max(i.version) FROM soil_tile i WHERE i.terrain_id = ?1 AND i.tx = o.tx AND i.ty = o.ty AND "
         " i.version <= ?2) ORDER BY o.ty, o.tx");
  s.Bind(1, int64_t(terrain)).Bind(2, version);
  while (s.Step()) out->push_back(TileKey{terrain, int32_t(s.Int(0)), int32_t(s.Int(1))});
  return s.status();
}

Status SqliteStore::ReadSoilTileAt(const TileKey& key, int64_t version, SoilTile* out) {
  std::lock_guard<std::mutex> lock(mu_);
  Stmt s(db_,
         "SELECT payload FROM soil_tile WHERE terrain_id = ? AND tx = ? AND ty = ? AND version <= ? "
         "ORDER BY version DESC LIMIT 1");
  s.Bind(1, int64_t(key.terrain)).Bind(2, int64_t(key.tx)).Bind(3, int64_t(key.ty)).Bind(4, version);
  if (!s.Step() || s.Blob(0).empty()) {
    VTIM_RETURN_IF_ERROR(s.status());
    return Status::NotFound("no soil state at " + TileName(key) + " in soil version " + std::to_string(version));
  }
  Status d = DecodeSoilTile(s.Blob(0), key, out);
  if (!d.ok()) return d.WithContext("soil state of " + TileName(key));
  return Status::Ok();
}

Status SqliteStore::RecordSessions(const std::vector<SessionRecord>& records) {
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < 4) return Status::FailedPrecondition(path_ + ": schema version " +
                                                             std::to_string(schema_version_) + " has no session table");
  return Atomically("recording sessions", [&]() -> Status {
    for (const SessionRecord& r : records) {
      Stmt s(db_,
             "INSERT OR REPLACE INTO session(id, terrain_id, client_name, opened_utc, closed_utc, end_reason, steps, "
             "wheels, energy) VALUES (?, ?, ?, ?, NULLIF(?, ''), NULLIF(?, ''), ?, ?, ?)");
      s.Bind(1, r.id).Bind(2, int64_t(r.terrain)).Bind(3, r.client_name).Bind(4, r.opened_utc);
      s.Bind(5, r.closed_utc).Bind(6, r.end_reason).Bind(7, r.steps).Bind(8, int64_t(r.wheels)).Bind(9, r.energy);
      VTIM_RETURN_IF_ERROR(s.Run().WithContext("session '" + r.id + "'"));
    }
    return Status::Ok();
  });
}

Status SqliteStore::ListSessions(uint32_t terrain, std::vector<SessionRecord>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  if (schema_version_ < 4) return Status::Ok();
  Stmt s(db_,
         "SELECT id, client_name, opened_utc, ifnull(closed_utc, ''), ifnull(end_reason, ''), steps, wheels, energy "
         "FROM session WHERE terrain_id = ? ORDER BY opened_utc, id");
  s.Bind(1, int64_t(terrain));
  while (s.Step()) {
    SessionRecord r;
    r.id = s.Text(0);
    r.terrain = terrain;
    r.client_name = s.Text(1);
    r.opened_utc = s.Text(2);
    r.closed_utc = s.Text(3);
    r.end_reason = s.Text(4);
    r.steps = s.Int(5);
    r.wheels = int32_t(s.Int(6));
    r.energy = s.Double(7);
    out->push_back(std::move(r));
  }
  return s.status();
}

StatusOr<int64_t> SqliteStore::CountSoilStateTiles(uint32_t terrain) {
  std::lock_guard<std::mutex> lock(mu_);
  Stmt s(db_,
         "SELECT count(*) FROM soil_tile o WHERE terrain_id = ?1 AND payload IS NOT NULL AND version = "
         "(SELECT max(version) FROM soil_tile i WHERE i.terrain_id = ?1 AND i.tx = o.tx AND i.ty = o.ty AND "
         " i.version <= (SELECT soil_version FROM terrain WHERE id = ?1))");
  s.Bind(1, int64_t(terrain));
  if (!s.Step()) return s.status();
  return s.Int(0);
}

Status SqliteStore::CheckIntegrity() {
  std::lock_guard<std::mutex> lock(mu_);
  Stmt s(db_, "PRAGMA integrity_check");
  std::string report;
  while (s.Step()) report += s.Text(0) + "\n";
  VTIM_RETURN_IF_ERROR(s.status());
  if (report != "ok\n") return Status::Corruption(path_ + ": integrity check: " + report.substr(0, 400));
  return Status::Ok();
}

Status SqliteStore::ScanTiles(uint32_t terrain, TileTable table,
                              const std::function<Status(const StoredTile&)>& visit) {
  std::lock_guard<std::mutex> lock(mu_);
  if (table == TileTable::kFilledNodes && schema_version_ < kGeometrySchema) return Status::Ok();
  if (table == TileTable::kRoadBlocks && schema_version_ < kRoadSchema) return Status::Ok();
  Stmt s(db_, table == TileTable::kRoadBlocks
                  ? "SELECT tx, ty, 0, 1, payload FROM road_block WHERE terrain_id = ? ORDER BY ty, tx"
              : table == TileTable::kSurface
                  ? "SELECT tx, ty, 0, 1, payload FROM surface_tile WHERE terrain_id = ? ORDER BY ty, tx"
              : table == TileTable::kSoil
                  ? "SELECT tx, ty, version, payload IS NOT NULL, payload FROM soil_tile WHERE terrain_id = ? "
                    "ORDER BY ty, tx, version"
                  : "SELECT tx, ty, 0, 1, bits FROM filled_node WHERE terrain_id = ? ORDER BY ty, tx");
  s.Bind(1, int64_t(terrain));
  StoredTile row;
  while (s.Step()) {
    row.tx = int32_t(s.Int(0));
    row.ty = int32_t(s.Int(1));
    row.version = s.Int(2);
    row.has_payload = s.Int(3) != 0;
    row.payload.assign(s.Blob(4));
    VTIM_RETURN_IF_ERROR(visit(row));
  }
  return s.status().WithContext(path_);
}

Status SqliteStore::PutStoredTiles(uint32_t terrain, TileTable table, const std::vector<StoredTile>& tiles) {
  std::lock_guard<std::mutex> lock(mu_);
  if (table == TileTable::kFilledNodes && schema_version_ < kGeometrySchema && !tiles.empty()) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no filled nodes; version 7 is needed");
  }
  if (table == TileTable::kRoadBlocks && schema_version_ < kRoadSchema && !tiles.empty()) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no road blocks; version 8 is needed");
  }
  return Atomically("writing stored tiles", [&]() -> Status {
    for (const StoredTile& t : tiles) {
      if (table == TileTable::kRoadBlocks) {
        Stmt s(db_, "INSERT OR REPLACE INTO road_block(terrain_id, tx, ty, payload) VALUES (?, ?, ?, ?)");
        s.Bind(1, int64_t(terrain)).Bind(2, int64_t(t.tx)).Bind(3, int64_t(t.ty)).BindBlob(4, t.payload);
        VTIM_RETURN_IF_ERROR(s.Run());
      } else if (table == TileTable::kFilledNodes) {
        Stmt s(db_, "INSERT OR REPLACE INTO filled_node(terrain_id, tx, ty, bits) VALUES (?, ?, ?, ?)");
        s.Bind(1, int64_t(terrain)).Bind(2, int64_t(t.tx)).Bind(3, int64_t(t.ty)).BindBlob(4, t.payload);
        VTIM_RETURN_IF_ERROR(s.Run());
      } else if (table == TileTable::kSurface) {
        Stmt s(db_, "INSERT OR REPLACE INTO surface_tile(terrain_id, tx, ty, payload) VALUES (?, ?, ?, ?)");
        s.Bind(1, int64_t(terrain)).Bind(2, int64_t(t.tx)).Bind(3, int64_t(t.ty)).BindBlob(4, t.payload);
        VTIM_RETURN_IF_ERROR(s.Run());
      } else {
        Stmt s(db_,
               "INSERT OR REPLACE INTO soil_tile(terrain_id, tx, ty, version, payload) "
               "VALUES (?, ?, ?, ?, CASE WHEN ? THEN ? END)");
        s.Bind(1, int64_t(terrain)).Bind(2, int64_t(t.tx)).Bind(3, int64_t(t.ty)).Bind(4, t.version);
        s.Bind(5, int64_t(t.has_payload)).BindBlob(6, t.payload);
        VTIM_RETURN_IF_ERROR(s.Run());
      }
    }
    return Status::Ok();
  });
}

Status SqliteStore::PutSnapshotRecord(uint32_t terrain, const SnapshotInfo& snapshot) {
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing snapshot", [&]() -> Status {
    Stmt s(db_,
           "INSERT OR REPLACE INTO snapshot(terrain_id, name, version, created_utc) "
           "VALUES (?, ?, ?, coalesce(NULLIF(?, ''), strftime('%Y-%m-%dT%H:%M:%SZ', 'now')))");
    s.Bind(1, int64_t(terrain)).Bind(2, snapshot.name).Bind(3, snapshot.version).Bind(4, snapshot.created_utc);
    return s.Run();
  });
}

Status SqliteStore::ListStepTags(std::vector<StepTag>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  if (schema_version_ < 5) return Status::Ok();
  Stmt s(db_, "SELECT session, sequence, step FROM step_tag ORDER BY session");
  while (s.Step()) out->push_back(StepTag{s.Text(0), uint64_t(s.Int(1)), uint64_t(s.Int(2))});
  return s.status().WithContext(path_);
}

Status SqliteStore::SetSoilVersion(uint32_t terrain, int64_t version) {
  if (version < 1) return Status::InvalidArgument("soil version must be >= 1");
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("setting soil version", [&]() -> Status {
    Stmt s(db_, "UPDATE terrain SET soil_version = ? WHERE id = ?");
    s.Bind(1, version).Bind(2, int64_t(terrain));
    VTIM_RETURN_IF_ERROR(s.Run());
    if (sqlite3_changes(db_) != 1) return Status::NotFound("no terrain with id " + std::to_string(terrain));
    return Status::Ok();
  });
}

}  // namespace vtim
