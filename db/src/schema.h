// The schema of a terrain database as a list of forward migrations, private to db/.
// Migration N takes a file from user_version N-1 to N; each runs in one transaction.
// docs/STORE.md describes the resulting tables.
#pragma once

namespace vtim::schema {

// SQL of migration `version` (1-based); nullptr past the last one.
const char* MigrationSql(int version);

}  // namespace vtim::schema
