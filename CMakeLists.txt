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
option(RACKDET_BUILD_FUZZERS "Build the libFuzzer targets, everything sanitized (Clang only; see scripts/fuzz.sh)" OFF)

include(GNUInstallDirs)
include(RackdetTargets)
include(RackdetFuzz)  # before any target: with RACKDET_BUILD_FUZZERS every target is instrumented
# An installed binary finds its data relative to itself (bin/../share/rackdet), so the
# tree stays relocatable; the configured prefix is the fallback.
file(RELATIVE_PATH RACKDET_DATADIR_FROM_BINDIR "${CMAKE_INSTALL_FULL_BINDIR}"
  "${CMAKE_INSTALL_FULL_DATADIR}/rackdet")

# The version lives in the project() line above and nowhere else: version.h carries it to
# the code, CPack to the packages; rackdet_revision adds the git commit for --version.
configure_file(include/rackdet/version.h.in
  "${PROJECT_BINARY_DIR}/generated/include/rackdet/version.h" @ONLY)
set(RACKDET_REVISION_SOURCE "${PROJECT_BINARY_DIR}/generated/git_revision.cc")
add_custom_target(rackdet_git_revision
  COMMAND "${CMAKE_COMMAND}" -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DOUTPUT=${RACKDET_REVISION_SOURCE} -P "${PROJECT_SOURCE_DIR}/cmake/GitRevision.cmake"
  BYPRODUCTS "${RACKDET_REVISION_SOURCE}"
  COMMENT "Reading the git revision" VERBATIM)
add_library(rackdet_revision STATIC "${RACKDET_REVISION_SOURCE}")
add_dependencies(rackdet_revision rackdet_git_revision)
target_include_directories(rackdet_revision PRIVATE "${PROJECT_SOURCE_DIR}/src")
include(RackdetSanitize)

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCVModules REQUIRED)
find_package(FLANNHeaders REQUIRED)
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)
find_package(LZ4 REQUIRED)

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
  src/leg_fit.cc
  src/oracle_fit.cc
  src/detector.cc
  src/metrics.cc
)
add_library(rackdet::core ALIAS rackdet_core)
target_include_directories(rackdet_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_core
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE OpenCV::imgproc FLANN::headers)
rackdet_set_warnings(rackdet_core)

# --- rackdet::io: file formats, pictures (later drivers, sockets, config).
add_library(rackdet_io
  src/scan_log.cc
  src/detector_io.cc
  src/internal/gzip_stream.cc
  src/model_io.cc
  src/reference_io.cc
  src/cascade_io.cc
  src/svg.cc
  src/rosbag_reader.cc
  src/carmen_reader.cc
  src/scan_source.cc
  src/scip2.cc
  src/cola_a.cc
  src/sensor_input.cc
  src/sensor_emulators.cc
)
add_library(rackdet::io ALIAS rackdet_io)
target_include_directories(rackdet_io PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_io PUBLIC rackdet_core PRIVATE ZLIB::ZLIB BZip2::BZip2 LZ4::LZ4)
rackdet_set_warnings(rackdet_io)

# --- The command-line tool: subcommands in src/cli, wired together by src/tools.
add_library(rackdet_cli STATIC
  src/cli/args.cc
  src/cli/paths.cc
  src/cli/detector_options.cc
  src/cli/evaluation.cc
  src/cli/simulate_command.cc
  src/cli/info_command.cc
  src/cli/render_command.cc
  src/cli/train_command.cc
  src/cli/reference_command.cc
  src/cli/replay_command.cc
  src/cli/eval_command.cc
  src/cli/bench_command.cc
  src/cli/convert_command.cc
  src/cli/emulate_command.cc
)
target_include_directories(rackdet_cli PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_cli PUBLIC rackdet_io rackdet_core)
target_compile_definitions(rackdet_cli PRIVATE
  RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RACKDET_BUILD_BINDIR="${PROJECT_BINARY_DIR}"
  RACKDET_INSTALL_DATADIR="${CMAKE_INSTALL_FULL_DATADIR}/rackdet"
  RACKDET_DATADIR_FROM_BINDIR="${RACKDET_DATADIR_FROM_BINDIR}")
rackdet_set_warnings(rackdet_cli)

add_executable(rackdet src/tools/rackdet_main.cc)
target_link_libraries(rackdet PRIVATE rackdet_cli rackdet_revision)
rackdet_set_warnings(rackdet)

if(RACKDET_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test binary per stage (test/<stage>_test.cc), so each builds and runs on its own.
  set(RACKDET_CORE_TESTS scan raycast simulator raster thread_pool template_matcher roi_merge
    haar_cascade cascade_trainer kdtree icp leg_fit reference_views detector metrics)
  set(RACKDET_IO_TESTS scan_log model_io svg rosbag_reader carmen_reader scan_source
    scip2 cola_a sensor_input)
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

# --- rackdetd: the daemon. rackdet_protocol (JSON, socket messages) is shared with
# `rackdet listen`; rackdet_daemon holds the loop, config (toml++) and systemd notify.
find_package(tomlplusplus REQUIRED)
find_library(RACKDET_SYSTEMD_LIBRARY systemd)
find_path(RACKDET_SYSTEMD_INCLUDE_DIR systemd/sd-daemon.h)
add_library(rackdet_protocol STATIC src/daemon/json.cc src/daemon/protocol.cc)
target_include_directories(rackdet_protocol PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_protocol PUBLIC rackdet_core)
rackdet_set_warnings(rackdet_protocol)
add_library(rackdet_daemon STATIC
  src/config.cc
  src/daemon/log.cc
  src/daemon/client.cc
  src/daemon/worker.cc
  src/daemon/notify.cc
  src/daemon/daemon.cc
  src/daemon/cli.cc
  src/daemon/detector_processor.cc
)
target_include_directories(rackdet_daemon PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rackdet_daemon PUBLIC rackdet_protocol rackdet_io rackdet_core
  PRIVATE tomlplusplus::tomlplusplus)
if(RACKDET_SYSTEMD_LIBRARY AND RACKDET_SYSTEMD_INCLUDE_DIR)
  target_link_libraries(rackdet_daemon PRIVATE ${RACKDET_SYSTEMD_LIBRARY})
  target_include_directories(rackdet_daemon SYSTEM PRIVATE ${RACKDET_SYSTEMD_INCLUDE_DIR})
  target_compile_definitions(rackdet_daemon PRIVATE RACKDET_HAVE_SYSTEMD=1)
else()
  message(STATUS "libsystemd not found: rackdetd is built without sd_notify")
endif()
rackdet_set_warnings(rackdet_daemon)
add_executable(rackdetd src/tools/rackdetd_main.cc)
target_link_libraries(rackdetd PRIVATE rackdet_daemon rackdet_revision)
rackdet_set_warnings(rackdetd)
target_sources(rackdet_cli PRIVATE src/cli/listen_command.cc)
target_link_libraries(rackdet_cli PUBLIC rackdet_protocol rackdet_daemon)
if(RACKDET_BUILD_TESTS)
  rackdet_add_gtest(protocol_test SOURCES test/protocol_test.cc LIBS rackdet_daemon)
  rackdet_add_gtest(config_test SOURCES test/config_test.cc LIBS rackdet_daemon)
  # The daemon with a fake detector (and a fake timed input), for the loop's integration tests.
  add_executable(rackdetd_fake test/daemon_fake_main.cc)
  target_link_libraries(rackdetd_fake PRIVATE rackdet_daemon)
  rackdet_set_warnings(rackdetd_fake)
  rackdet_add_gtest(daemon_test SOURCES test/daemon_test.cc LIBS rackdet_daemon)
  target_compile_definitions(daemon_test PRIVATE
    RACKDET_DAEMON_BINARY="$<TARGET_FILE:rackdetd>"
    RACKDET_FAKE_DAEMON_BINARY="$<TARGET_FILE:rackdetd_fake>"
    RACKDET_TEST_EMULATOR="${CMAKE_CROSSCOMPILING_EMULATOR}"
    RACKDET_CLI_BINARY="$<TARGET_FILE:rackdet>")
  add_dependencies(daemon_test rackdetd rackdetd_fake rackdet)
  # Sensors, clients and the host misbehaving, against rackdetd_fake.
  rackdet_add_gtest(daemon_fault_test SOURCES test/daemon_fault_test.cc LIBS rackdet_daemon)
  target_compile_definitions(daemon_fault_test PRIVATE
    RACKDET_FAKE_DAEMON_BINARY="$<TARGET_FILE:rackdetd_fake>"
    RACKDET_TEST_EMULATOR="${CMAKE_CROSSCOMPILING_EMULATOR}")
  add_dependencies(daemon_fault_test rackdetd_fake)
endif()

if(RACKDET_BUILD_BENCHMARKS AND NOT CMAKE_CROSSCOMPILING)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(rackdet_stage_bench test/stage_bench.cc)
    target_link_libraries(rackdet_stage_bench PRIVATE rackdet_io benchmark::benchmark)
    target_compile_definitions(rackdet_stage_bench PRIVATE RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endif()
endif()

if(RACKDET_BUILD_FUZZERS)
  # One libFuzzer binary per input surface; scripts/fuzz.sh builds the seeds and runs them.
  add_custom_target(rackdet_fuzzers)
  foreach(reader IN ITEMS scan_log rosbag_reader carmen_reader scip2 cola_a rack_model
      reference_io cascade_io)
    rackdet_add_fuzzer(${reader}_fuzz LIBS rackdet_io)
  endforeach()
  rackdet_add_fuzzer(config_fuzz LIBS rackdet_daemon)
  rackdet_add_fuzzer(protocol_fuzz LIBS rackdet_protocol)
  # Writes the generated seeds (small bags, SCIP 2.0 and CoLa-A sessions) into a directory.
  add_executable(rackdet_fuzz_seeds test/fuzz/make_seeds.cc)
  target_link_libraries(rackdet_fuzz_seeds PRIVATE rackdet_io BZip2::BZip2 LZ4::LZ4)
  target_include_directories(rackdet_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/test)
  rackdet_set_warnings(rackdet_fuzz_seeds)
  add_dependencies(rackdet_fuzzers rackdet_fuzz_seeds)
endif()

include(RackdetInstall)
