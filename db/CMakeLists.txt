# db/: the terrain store, in an SQLite file or (where libpqxx is found) a PostgreSQL
# database. Depends on the shared tile layouts only.
add_library(vtim_db STATIC src/store.cc src/store_open.cc src/store_checks.cc src/schema.cc src/writer_lock.cc)
target_include_directories(vtim_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vtim_db PUBLIC vtim_tile vtim_mechanics PRIVATE SQLite::SQLite3)

# The PostgreSQL store: Debian's libpqxx-dev (libpqxx 6.4 on Debian 12) and libpq.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(PQXX IMPORTED_TARGET libpqxx)
  pkg_check_modules(PQ IMPORTED_TARGET libpq)
endif()
if(PQXX_FOUND AND PQ_FOUND)
  message(STATUS "vtim: PostgreSQL store with libpqxx ${PQXX_VERSION}")
  target_sources(vtim_db PRIVATE src/pg_store.cc src/pg_rows.cc src/pg_schema.cc src/pg_shared.cc)
  target_link_libraries(vtim_db PRIVATE PkgConfig::PQXX PkgConfig::PQ)
  target_compile_definitions(vtim_db PRIVATE VTIM_HAVE_POSTGRES)
  set(VTIM_HAVE_POSTGRES ON CACHE INTERNAL "the store can open PostgreSQL databases")
else()
  message(STATUS "vtim: no libpqxx (libpqxx-dev): the store opens SQLite files only")
  set(VTIM_HAVE_POSTGRES OFF CACHE INTERNAL "the store can open PostgreSQL databases")
endif()
