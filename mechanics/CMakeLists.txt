# mechanics/: physics and geometry, host and device, no I/O.
#   vtim_base       header-only: Status, the host/device macro
#   vtim_tile       the tile layouts shared with db/ and cache/, their codec, TileSource
#   vtim_mechanics  surface geometry (bicubic, NURBS), soil parameters
add_library(vtim_base INTERFACE)
target_include_directories(vtim_base INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

add_library(vtim_tile STATIC src/uscs.cc src/nurbs_patch.cc src/tile_codec.cc src/terrain_rasters.cc src/road_block.cc)
target_link_libraries(vtim_tile PUBLIC vtim_base)

add_library(vtim_mechanics STATIC src/soil_parameters.cc src/soil_state.cc src/soil_step.cc src/cluster_hierarchy.cc src/stress_batch.cc src/thread_pool.cc src/tire.cc)
target_link_libraries(vtim_mechanics PUBLIC vtim_tile)
# The soil step's pair loop (stress_batch.cc) is written to be vectorised; -O3 lets GCC.
# -fno-trapping-math lets it vectorise the loops that take a positive part (a compare
# and a select per pair): the values are the same, only floating-point exception flags,
# which nothing reads, may differ.
set_source_files_properties(src/stress_batch.cc PROPERTIES COMPILE_OPTIONS "-O3;-fno-trapping-math")
