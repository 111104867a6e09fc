# cache/: the engine. Tile cache and query pipeline over a TileSource; no SQLite,
# gRPC or GDAL, so it builds on the GPU machine.
add_library(vtim_cache STATIC src/cpu_engine.cc src/cpu_soil.cc src/cpu_wheels.cc src/engine.cc src/memory_tile_source.cc)
target_include_directories(vtim_cache PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vtim_cache PUBLIC vtim_mechanics Threads::Threads)
