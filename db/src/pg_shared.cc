// PgStore's parts for several servers on one database (docs/ARCHITECTURE.md,
// "Several servers, one terrain"): the step-number blocks of shared writers, the
// name other connections see this one by, and the liveness of the connection. The
// tile claims are in pg_store.cc beside the writer lock.
#include <pqxx/pqxx>

#include "pg_store.h"
#include "pg_util.h"

namespace vtim {
namespace {

using pg::Tx;

// The transaction lock under which shared writers make and move the sequence: one
// 64-bit advisory key beside the writer lock's (0x7674696d + 1).
constexpr int64_t kStepBlockLockKey = PgStore::kWriterLockKey + 1;

}  // namespace

Status PgStore::PrepareStepBlocks() {
  return Atomically("preparing step-number blocks", [&](Tx& tx) -> Status {
    tx.exec_params("SELECT pg_advisory_xact_lock($1)", kStepBlockLockKey);
    tx.exec("CREATE SEQUENCE IF NOT EXISTS step_block AS bigint MINVALUE 0 START 0");
    // Blocks handed out so far end at (last_value + 1) * kStepBlock (none yet: 0).
    // A lone writer may have numbered steps beyond that since; the next block then
    // starts above its durable step. While a shared writer runs no lone one can, and
    // shared writers' durable steps lie inside their blocks: the sequence is then
    // left as it is (a running writer's nextval is never undone).
    const pqxx::row seq = tx.exec1("SELECT last_value, is_called FROM step_block");
    const int64_t handed = seq[1].as<bool>() ? (seq[0].as<int64_t>() + 1) * kStepBlock : 0;
    const pqxx::result d = tx.exec("SELECT value::numeric FROM meta WHERE key = 'durable_step'");
    const int64_t durable = d.empty() || d[0][0].is_null() ? 0 : d[0][0].as<int64_t>();
    if (durable > handed) {
      tx.exec_params("SELECT setval('step_block', $1, false)", (durable + kStepBlock - 1) / kStepBlock);
    }
    return Status::Ok();
  });
}

Status PgStore::ReserveStepNumbers(uint64_t* first, uint64_t* last) {
  if (!shared_writer_) return Status::Unimplemented(name_ + ": step numbers come in blocks for shared writers only");
  std::lock_guard<std::mutex> lock(mu_);
  VTIM_RETURN_IF_ERROR(CheckWritableLocked());
  int64_t block = 0;
  VTIM_RETURN_IF_ERROR(Read("reserving step numbers", [&](Tx& tx) -> Status {
    block = tx.exec1("SELECT nextval('step_block')")[0].as<int64_t>();
    return Status::Ok();
  }));
  *first = uint64_t(block) * uint64_t(kStepBlock) + 1;
  *last = uint64_t(block + 1) * uint64_t(kStepBlock);
  return Status::Ok();
}

Status PgStore::SetClientName(const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  return Read("setting application_name", [&](Tx& tx) -> Status {
    // PostgreSQL keeps 63 bytes of it: the address comes first.
    tx.exec("SET application_name = " + tx.quote(name.substr(0, 63)));
    return Status::Ok();
  });
}

Status PgStore::CheckConnection() {
  std::lock_guard<std::mutex> lock(mu_);
  if (tx_) return CheckWritableLocked();  // a transaction is in use: its own calls notice
  Status s = Read("checking the connection", [&](Tx& tx) -> Status {
    tx.exec("SELECT 1");
    return Status::Ok();
  });
  if (!s.ok() || !conn_->is_open()) {
    connection_lost_.store(true, std::memory_order_release);
    return read_only_ ? s : CheckWritableLocked();
  }
  return Status::Ok();
}

}  // namespace vtim
