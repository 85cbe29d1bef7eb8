# An integrator's project, built by CI against the *installed* rackdet package (never the
# source tree): proves find_package(rackdet) gives every installed library, each one called.
#   cmake -S test/install_consumer -B build/consumer -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.25)
project(rackdet_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(rackdet 0.1 REQUIRED)

add_executable(dock_check dock_check.cc)
# One of each layer's libraries (README, "Layout"); dock_check.cc calls into every one.
target_link_libraries(dock_check PRIVATE rackdet::core rackdet::detect rackdet::formats
  rackdet::sensors rackdet::sim rackdet::train rackdet::eval rackdet::protocol rackdet::config)
