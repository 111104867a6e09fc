// Thin RAII helpers over the SQLite C API, private to db/. Not synchronised: the
// Store serialises all use of its connection.
#pragma once

#include <sqlite3.h>
#include <sys/resource.h>
#include <sys/statvfs.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "vtim/base/status.h"

namespace vtim::sqlite {

// What the process and the file system say about a failed write to `path`: SQLite's
// I/O errors do not keep errno, so the likely causes are looked up when one happens.
// Sets *no_space for a file-size limit (RLIMIT_FSIZE) or under 64 MiB free, and
// *read_only for a file system mounted read-only. Empty when none of them holds.
inline std::string WriteTrouble(const char* path, bool* no_space, bool* read_only) {
  std::string why;
  rlimit limit{};
  if (getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    why += "; this process may not write files beyond " + std::to_string(uint64_t(limit.rlim_cur)) +
           " bytes (RLIMIT_FSIZE, File too large)";
    *no_space = true;
  }
  struct statvfs fs {};
  if (path && *path && statvfs(path, &fs) == 0) {
    const uint64_t free = uint64_t(fs.f_bavail) * uint64_t(fs.f_frsize);
    if (fs.f_flag & ST_RDONLY) {
      why += "; the file system holding it is read-only";
      *read_only = true;
    } else if (free < (uint64_t(64) << 20)) {
      why += "; the file system holding it has " + std::to_string(free >> 10) + " KiB free (No space left on device)";
      *no_space = true;
    }
  }
  return why;
}

// A Status for a failed SQLite call on `db`, with what was being done, SQLite's
// message and code, and the cause where it is known: the operating system's error,
// or for an I/O error the file-size limit, the free space or a read-only file system
// (WriteTrouble), so that the message names it. A full disk (SQLITE_FULL, ENOSPC,
// EFBIG, EDQUOT, a file-size limit) is ResourceExhausted; a read-only file or file
// system is FailedPrecondition; corruption is Corruption; the rest is IOError.
inline Status Error(sqlite3* db, std::string_view what) {
  const int code = sqlite3_extended_errcode(db);
  const int primary = code & 0xff;
  // The OS error is current only for the codes that come from a file operation.
  const bool from_os = primary == SQLITE_IOERR || primary == SQLITE_FULL || primary == SQLITE_CANTOPEN ||
                       primary == SQLITE_READONLY || primary == SQLITE_PERM;
  const int os = from_os ? sqlite3_system_errno(db) : 0;
  std::string m = std::string(what) + ": " + sqlite3_errmsg(db) + " (sqlite " + std::to_string(code);
  if (os != 0) m += "; " + std::string(std::strerror(os)) + ", errno " + std::to_string(os);
  m += ")";
  bool no_space = primary == SQLITE_FULL || os == ENOSPC || os == EFBIG || os == EDQUOT;
  bool read_only = os == EROFS || os == EACCES || os == EPERM;
  if (primary == SQLITE_IOERR || primary == SQLITE_FULL) {
    const char* file = sqlite3_db_filename(db, "main");
    const std::string trouble = WriteTrouble(file, &no_space, &read_only);
    if (!trouble.empty()) m += ": writing " + std::string(file) + trouble;
  }
  if (no_space) m += ": the disk is full or the file may not grow";
  switch (primary) {
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB: return Status::Corruption(m);
    case SQLITE_CONSTRAINT: return Status::InvalidArgument(m);
    case SQLITE_READONLY:
    case SQLITE_PERM: return Status::FailedPrecondition(m);
    default: break;
  }
  if (no_space) return Status::ResourceExhausted(m);
  if (read_only) return Status::FailedPrecondition(m);
  return Status::IOError(m);
}

inline Status Exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string m = err ? err : "unknown error";
    sqlite3_free(err);
    return Error(db, std::string("executing SQL (") + m + ")");
  }
  return Status::Ok();
}

// A prepared statement; bind with 1-based indices, read columns 0-based.
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) {
      status_ = Error(db, std::string("preparing \"") + sql + "\"");
      stmt_ = nullptr;
    }
  }
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  const Status& status() const { return status_; }
  Stmt& Bind(int i, int64_t v) { Check(sqlite3_bind_int64(stmt_, i, v)); return *this; }
  Stmt& Bind(int i, double v) { Check(sqlite3_bind_double(stmt_, i, v)); return *this; }
  Stmt& Bind(int i, std::string_view v) {
    Check(sqlite3_bind_text(stmt_, i, v.data(), int(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
  Stmt& BindBlob(int i, std::string_view v) {
    Check(sqlite3_bind_blob(stmt_, i, v.data(), int(v.size()), SQLITE_TRANSIENT));
    return *this;
  }

  // Steps once: true with a row, false when done; errors land in status().
  bool Step() {
    if (!status_.ok() || !stmt_) return false;
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) status_ = Error(db_, "stepping statement");
    return false;
  }
  // Runs a statement that returns no rows.
  Status Run() {
    while (Step()) {
    }
    return status_;
  }

  int64_t Int(int c) const { return sqlite3_column_int64(stmt_, c); }
  double Double(int c) const { return sqlite3_column_double(stmt_, c); }
  std::string Text(int c) const {
    const auto* p = sqlite3_column_text(stmt_, c);
    return p ? std::string(reinterpret_cast<const char*>(p), size_t(sqlite3_column_bytes(stmt_, c))) : std::string();
  }
  std::string_view Blob(int c) const {
    const void* p = sqlite3_column_blob(stmt_, c);
    return p ? std::string_view(static_cast<const char*>(p), size_t(sqlite3_column_bytes(stmt_, c))) : std::string_view();
  }

 private:
  void Check(int rc) {
    if (rc != SQLITE_OK && status_.ok()) status_ = Error(db_, "binding parameter");
  }
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  Status status_;
};

}  // namespace vtim::sqlite
