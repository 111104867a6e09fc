# cache/: the engine. Tile cache and query pipeline over a TileSource; no SQLite,
# gRPC or GDAL, so it builds on the GPU machine.
add_library(vtim_cache STATIC src/terrain_engine.cc src/memory_budget.cc src/soil_cache.cc src/soil_step_pipeline.cc src/tile_ownership.cc src/wheel_step.cc src/step_trace.cc
                       src/cpu_backend.cc src/memory_tile_source.cc src/tile_quarantine.cc)
target_include_directories(vtim_cache PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vtim_cache PUBLIC vtim_mechanics Threads::Threads)

# The CUDA backend's device code (built where nvcc is found; sm_90).
if(VTIM_HAVE_CUDA)
  add_library(vtim_cuda STATIC cuda/soil_kernels.cu cuda/soil_step_cuda.cu cuda/device_soil_state.cu cuda/tire_cuda.cu
              cuda/device_surface_cache.cu
              cuda/cuda_backend.cc)
  target_include_directories(vtim_cuda PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cuda)
  target_link_libraries(vtim_cuda PUBLIC vtim_cache CUDA::cudart)
  set_target_properties(vtim_cuda PROPERTIES CUDA_ARCHITECTURES 90)
  target_compile_options(vtim_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -lineinfo>)
endif()

# The engine factory (MakeEngine): the one place that chooses a backend, so that
# nothing above it needs to know whether this build has CUDA.
add_library(vtim_engine STATIC src/make_engine.cc)
target_link_libraries(vtim_engine PUBLIC vtim_cache)
if(VTIM_HAVE_CUDA)
  target_link_libraries(vtim_engine PRIVATE vtim_cuda)
  target_compile_definitions(vtim_engine PRIVATE VTIM_WITH_CUDA=1)
endif()
