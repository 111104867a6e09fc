# db/: the SQLite terrain store. Depends on the shared tile layouts only.
add_library(vtim_db STATIC src/store.cc src/store_open.cc src/schema.cc src/writer_lock.cc)
target_include_directories(vtim_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vtim_db PUBLIC vtim_tile vtim_mechanics PRIVATE SQLite::SQLite3)
