# tools/: command-line programs. vtim-import reads the database through db/ directly.
add_library(vtim_import_lib STATIC import/raster.cc import/terrain_import.cc import/nurbs_json.cc
                                   import/demo_terrain.cc import/opencrg.cc import/crg_data.cc
                                   import/crg_line_ends.cc import/crg_reference_line.cc import/crg_resample.cc
                                   import/soil_map.cc import/copy_terrain.cc)
target_include_directories(vtim_import_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/import)
target_link_libraries(vtim_import_lib PUBLIC vtim_db GDAL::GDAL nlohmann_json::nlohmann_json)

add_executable(vtim-import import/main.cc)
target_link_libraries(vtim-import PRIVATE vtim_import_lib vtim_cli)
set_target_properties(vtim-import PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# vtim-lab: the mechanics without a server (CSV in and out, the paper's experiments).
add_library(vtim_lab_lib STATIC lab/csv_table.cc lab/experiments.cc lab/png_image.cc)
target_include_directories(vtim_lab_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/lab)
target_link_libraries(vtim_lab_lib PUBLIC vtim_mechanics PNG::PNG PRIVATE vtim_cli)
add_executable(vtim-lab lab/main.cc)
target_link_libraries(vtim-lab PRIVATE vtim_lab_lib vtim_cli)
set_target_properties(vtim-lab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# vtim-inspect: reads a terrain database read-only (no server): summaries, maps,
# profiles, snapshot differences, GeoTIFF and VTK exports.
add_library(vtim_inspect_lib STATIC inspect/args.cc inspect/soil_view.cc inspect/surface.cc inspect/layers.cc
                                    inspect/summary.cc inspect/font.cc inspect/render.cc inspect/profile.cc
                                    inspect/export.cc inspect/serve.cc inspect/serve_page.cc)
target_include_directories(vtim_inspect_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/inspect)
# serve: the live web view, over cpp-httplib (Debian's libcpp-httplib-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
target_link_libraries(vtim_inspect_lib PUBLIC vtim_db vtim_mechanics GDAL::GDAL PNG::PNG
                                       PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json Threads::Threads)
add_executable(vtim-inspect inspect/main.cc)
target_link_libraries(vtim-inspect PRIVATE vtim_inspect_lib vtim_cli)
set_target_properties(vtim-inspect PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# vtim-drive: a reference simulator client over the public gRPC API only, through
# libvtim_client (clients/cpp; no engine, no store).
add_library(vtim_drive_lib STATIC drive/vehicle.cc drive/vehicle_json.cc drive/dynamics.cc drive/control.cc
                                  drive/path.cc drive/route.cc drive/report.cc drive/options.cc
                                  drive/run.cc)
target_include_directories(vtim_drive_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/drive)
target_link_libraries(vtim_drive_lib PUBLIC vtim_base vtim_client_static vtim_cli PRIVATE nlohmann_json::nlohmann_json)
add_executable(vtim-drive drive/main.cc)
target_link_libraries(vtim-drive PRIVATE vtim_drive_lib)
set_target_properties(vtim-drive PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# vtim_cli: the command-line grammar every program shares (CLI11; --help, -h, --version,
# exit status 2 for a bad command line). vtim-server links it too.
add_library(vtim_cli STATIC cli/command_line.cc cli/input_file.cc)
target_include_directories(vtim_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cli/include)
target_link_libraries(vtim_cli PUBLIC CLI11::CLI11)
target_compile_definitions(vtim_cli PRIVATE VTIM_VERSION="${PROJECT_VERSION}")
