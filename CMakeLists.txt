cmake_minimum_required(VERSION 3.25)
project(rackdet VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Rack-docking detector for autonomous mobile robots with 2-D LiDAR")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")

option(RACKDET_BUILD_TESTS "Build the GoogleTest suites" ON)
option(RACKDET_BUILD_BENCHMARKS "Build the Google Benchmark stage benchmarks (host only)" ON)

include(GNUInstallDirs)
include(RackdetTargets)

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCVModules REQUIRED)
find_package(FLANNHeaders REQUIRED)
find_package(ZLIB REQUIRED)

# --- rackdet::core: pure computation, no files, no sockets, no threads it was not given.
add_library(rackdet_core
  src/scan.cc
  src/raycast.cc
  src/simulator.cc
  src/raster.cc
  src/thread_pool.cc
  src/template_matcher.cc
  src/roi_merge.cc
  src/haar_cascade.cc
  src/cascade_trainer.cc
  src/kdtree.cc
  src/icp.cc
  src/reference_views.cc
  src/detector.cc
  src/metrics.cc
)
add_library(rackdet::core ALIAS rackdet_core)
target_include_directories(rackdet_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_core
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE OpenCV::imgproc FLANN::headers)
rackdet_set_warnings(rackdet_core)

# --- rackdet::io: file formats, pictures (later drivers, sockets, config).
add_library(rackdet_io
  src/scan_log.cc
  src/model_io.cc
  src/svg.cc
)
add_library(rackdet::io ALIAS rackdet_io)
target_include_directories(rackdet_io PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_io PUBLIC rackdet_core PRIVATE ZLIB::ZLIB)
rackdet_set_warnings(rackdet_io)

# --- The command-line tool: subcommands in src/cli, wired together by src/tools.
add_library(rackdet_cli STATIC
  src/cli/args.cc
  src/cli/simulate_command.cc
  src/cli/info_command.cc
  src/cli/render_command.cc
  src/cli/train_command.cc
  src/cli/reference_command.cc
  src/cli/replay_command.cc
  src/cli/eval_command.cc
  src/cli/bench_command.cc
)
target_include_directories(rackdet_cli PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_cli PUBLIC rackdet_io rackdet_core)
target_compile_definitions(rackdet_cli PRIVATE
  RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RACKDET_INSTALL_DATADIR="${CMAKE_INSTALL_FULL_DATADIR}/rackdet"
  RACKDET_VERSION="${PROJECT_VERSION}")
rackdet_set_warnings(rackdet_cli)

add_executable(rackdet src/tools/rackdet_main.cc)
target_link_libraries(rackdet PRIVATE rackdet_cli)
target_compile_definitions(rackdet PRIVATE RACKDET_VERSION="${PROJECT_VERSION}")
rackdet_set_warnings(rackdet)

if(RACKDET_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test binary per stage (test/<stage>_test.cc), so each builds and runs on its own.
  set(RACKDET_CORE_TESTS scan raycast simulator raster thread_pool template_matcher roi_merge
    haar_cascade cascade_trainer kdtree icp reference_views detector metrics)
  set(RACKDET_IO_TESTS scan_log model_io svg)
  foreach(stage IN LISTS RACKDET_CORE_TESTS)
    rackdet_add_gtest(${stage}_test SOURCES test/${stage}_test.cc LIBS rackdet_core rackdet_io)
  endforeach()
  foreach(stage IN LISTS RACKDET_IO_TESTS)
    rackdet_add_gtest(${stage}_test SOURCES test/${stage}_test.cc LIBS rackdet_io)
  endforeach()
  rackdet_add_gtest(rackdet_cli_tests SOURCES test/cli_test.cc LIBS rackdet_cli)
  target_compile_definitions(rackdet_cli_tests PRIVATE
    RACKDET_CLI_BINARY="$<TARGET_FILE:rackdet>")
  add_dependencies(rackdet_cli_tests rackdet)
endif()

if(RACKDET_BUILD_BENCHMARKS AND NOT CMAKE_CROSSCOMPILING)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(rackdet_stage_bench test/stage_bench.cc)
    target_link_libraries(rackdet_stage_bench PRIVATE rackdet_io benchmark::benchmark)
    target_compile_definitions(rackdet_stage_bench PRIVATE RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endif()
endif()
