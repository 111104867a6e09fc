// The PostgreSQL schema of a terrain database as forward migrations, private to db/:
// the tables of schema.cc in PostgreSQL's types. Migration N takes a database from
// schema version N-1 to N (the meta row 'schema_version'); each runs in one
// transaction. docs/STORE.md describes the resulting tables.
#pragma once

namespace vtim::pg_schema {

// SQL of migration `version` (1-based); nullptr past the last one.
const char* MigrationSql(int version);

}  // namespace vtim::pg_schema
