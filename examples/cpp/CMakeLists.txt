# Examples of libvtim_client, built out of the vtim tree against the installed package:
#   cmake --install build --prefix /opt/vtim --component vtim_client
#   cmake -S examples/cpp -B /tmp/examples -DCMAKE_PREFIX_PATH=/opt/vtim && cmake --build /tmp/examples
cmake_minimum_required(VERSION 3.16)
project(vtim_client_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(vtim_client 0.1 REQUIRED)

add_executable(fixed_step fixed_step.cc)    # a fixed-step loop: the server's tire on one wheel
target_link_libraries(fixed_step PRIVATE vtim_client::vtim_client)
add_executable(rigid_wheel rigid_wheel.cc)  # the simulator's own rigid wheel, the soil from ApplyLoads
target_link_libraries(rigid_wheel PRIVATE vtim_client::vtim_client)
