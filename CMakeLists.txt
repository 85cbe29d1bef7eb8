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
find_package(FLANNHeaders REQUIRED)
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)
find_package(LZ4 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)  # the command lines of rackdet and rackdetd (header-only)
find_package(nlohmann_json 3 REQUIRED)
find_library(RACKDET_SYSTEMD_LIBRARY systemd)
find_path(RACKDET_SYSTEMD_INCLUDE_DIR systemd/sd-daemon.h)

# --- The layers (README, "Layout"): one library each, dependencies pointing one way:
#
#   core <- detect <- formats, sensors <- config <- daemon, cli
#                  <- track (the tracker: no I/O)
#                  <- sim, train, eval (offline tooling: never linked into rackdetd)
#                  <- protocol (the socket's messages)
#
# Public headers are include/rackdet/<layer>/, sources src/<layer>/, tests test/<layer>/.
rackdet_add_layer(core
  SOURCES src/core/scan.cc src/core/thread_pool.cc src/core/kdtree.cc src/core/nearest_grid.cc
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE FLANN::headers)
rackdet_add_layer(detect
  SOURCES src/detect/raster.cc src/detect/template_matcher.cc src/detect/template_matcher_dense.cc
    src/detect/internal/match_search.cc src/detect/internal/hit_grids.cc src/detect/roi_merge.cc
    src/detect/haar_cascade.cc src/detect/reference_view.cc src/detect/icp.cc
    src/detect/leg_fit.cc src/detect/beam_model.cc src/detect/range_fit.cc
    src/detect/beam_verifier.cc
    src/detect/sliding_cascade.cc src/detect/roi_cascade.cc
    src/detect/leg_checks.cc src/detect/refinement.cc src/detect/hypothesis.cc
    src/detect/arbitration.cc src/detect/detector_config.cc src/detect/detector.cc
  PUBLIC rackdet_core)
rackdet_add_layer(formats
  SOURCES src/formats/scan_log.cc src/formats/rosbag_reader.cc src/formats/rosbag_odometry.cc
    src/formats/carmen_reader.cc src/formats/internal/ros_definition.cc
    src/formats/scan_source.cc src/formats/model_io.cc src/formats/reference_io.cc
    src/formats/reference_binary.cc src/formats/cascade_io.cc src/formats/detector_io.cc
    src/formats/internal/gzip_stream.cc
  PUBLIC rackdet_detect
  PRIVATE ZLIB::ZLIB BZip2::BZip2 LZ4::LZ4)
rackdet_add_layer(sensors
  SOURCES src/sensors/scip2.cc src/sensors/cola_a.cc src/sensors/sensor_input.cc
  PUBLIC rackdet_core
  PRIVATE rackdet_formats)  # replay: reads recorded logs as if live
rackdet_add_layer(sim
  SOURCES src/sim/raycast.cc src/sim/simulator.cc src/sim/world.cc src/sim/look_alike.cc
    src/sim/look_alike_items.cc src/sim/docking_run.cc src/sim/sensor_emulators.cc
  PUBLIC rackdet_core
  PRIVATE rackdet_sensors)  # the emulators speak the sensors' protocols
rackdet_add_layer(train
  SOURCES src/train/cascade_trainer.cc src/train/reference_views.cc
  PUBLIC rackdet_detect
  PRIVATE rackdet_sim)
rackdet_add_layer(eval
  SOURCES src/eval/metrics.cc src/eval/oracle_fit.cc src/eval/crb.cc src/eval/svg.cc
  PUBLIC rackdet_detect
  PRIVATE rackdet_sim)  # the CRB's beams: the simulator's exact ray cast
rackdet_add_layer(track
  SOURCES src/track/tracker.cc src/track/leg_pose_fit.cc src/track/odometry_gate.cc
  PUBLIC rackdet_detect)
rackdet_add_layer(protocol
  SOURCES src/protocol/json.cc src/protocol/json_reader.cc src/protocol/protocol.cc
  PUBLIC rackdet_detect rackdet_track
  # Header-only and used by json_reader.cc alone (no public header includes it): nothing to
  # link, so the installed package does not depend on it.
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
rackdet_add_layer(config
  SOURCES src/config/config.cc src/config/detector_params.cc
  PUBLIC rackdet_sensors rackdet_detect rackdet_track  # [tracking]: TrackingConfig
  PRIVATE tomlplusplus::tomlplusplus)

# --- rackdetd: the loop, the clients, requests, counters, reload, systemd notify; headers
#     private (src/daemon).
rackdet_add_layer(daemon NOT_INSTALLED
  SOURCES src/daemon/log.cc src/daemon/client.cc src/daemon/worker.cc src/daemon/notify.cc
    src/daemon/stats.cc src/daemon/poller.cc src/daemon/listen_socket.cc
    src/daemon/client_hub.cc src/daemon/scan_pipeline.cc src/daemon/requests.cc
    src/daemon/reload.cc src/daemon/event_loop.cc src/daemon/daemon.cc src/daemon/cli.cc
    src/daemon/detector_processor.cc src/daemon/startup_check.cc
  PUBLIC rackdet_config rackdet_protocol rackdet_formats rackdet_sensors
  PRIVATE CLI11::CLI11)
if(RACKDET_SYSTEMD_LIBRARY AND RACKDET_SYSTEMD_INCLUDE_DIR)
  target_link_libraries(rackdet_daemon PRIVATE ${RACKDET_SYSTEMD_LIBRARY})
  target_include_directories(rackdet_daemon SYSTEM PRIVATE ${RACKDET_SYSTEMD_INCLUDE_DIR})
  target_compile_definitions(rackdet_daemon PRIVATE RACKDET_HAVE_SYSTEMD=1)
else()
  message(STATUS "libsystemd not found: rackdetd is built without sd_notify")
endif()
add_executable(rackdetd src/tools/rackdetd_main.cc)
target_link_libraries(rackdetd PRIVATE rackdet_daemon rackdet_revision)
rackdet_set_warnings(rackdetd)

# --- rackdet: the tool's subcommands (src/cli), headers private.
rackdet_add_layer(cli NOT_INSTALLED
  SOURCES src/cli/options.cc src/cli/paths.cc src/cli/detector_options.cc src/cli/evaluation.cc
    src/cli/simulate_command.cc src/cli/info_command.cc src/cli/render_command.cc
    src/cli/train_command.cc src/cli/reference_command.cc src/cli/replay_command.cc
    src/cli/eval_command.cc src/cli/bench_command.cc src/cli/convert_command.cc
    src/cli/emulate_command.cc src/cli/listen_command.cc src/cli/replay_jsonl.cc
    src/cli/regression.cc src/cli/regress_command.cc src/cli/track_evaluation.cc
  PUBLIC rackdet_config rackdet_protocol rackdet_formats rackdet_sensors rackdet_sim
    rackdet_train rackdet_eval rackdet_track CLI11::CLI11)
target_compile_definitions(rackdet_cli PRIVATE
  RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RACKDET_BUILD_BINDIR="${PROJECT_BINARY_DIR}"
  RACKDET_INSTALL_DATADIR="${CMAKE_INSTALL_FULL_DATADIR}/rackdet"
  RACKDET_DATADIR_FROM_BINDIR="${RACKDET_DATADIR_FROM_BINDIR}")
add_executable(rackdet src/tools/rackdet_main.cc)
target_link_libraries(rackdet PRIVATE rackdet_cli rackdet_revision)
rackdet_set_warnings(rackdet)

if(RACKDET_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test binary per stage (test/<layer>/<stage>_test.cc), so each builds and runs on
  # its own. Tests may use any layer to build their scenes (the simulator above all).
  set(_offline rackdet_sim rackdet_train rackdet_eval rackdet_formats rackdet_sensors)
  foreach(stage IN ITEMS scan thread_pool kdtree nearest_grid)
    rackdet_add_gtest(${stage}_test SOURCES test/core/${stage}_test.cc LIBS rackdet_core ${_offline})
  endforeach()
  foreach(stage IN ITEMS raster template_matcher template_matcher_search roi_merge haar_cascade
      icp leg_fit range_fit beam_verifier leg_checks arbitration detector)
    rackdet_add_gtest(${stage}_test SOURCES test/detect/${stage}_test.cc LIBS rackdet_detect ${_offline})
  endforeach()
  foreach(stage IN ITEMS scan_log scan_log_odometry model_io rosbag_reader rosbag_odometry
      carmen_reader scan_source reference_io cascade_io)
    rackdet_add_gtest(${stage}_test SOURCES test/formats/${stage}_test.cc LIBS rackdet_formats ${_offline})
  endforeach()
  foreach(stage IN ITEMS scip2 cola_a sensor_input)
    rackdet_add_gtest(${stage}_test SOURCES test/sensors/${stage}_test.cc LIBS rackdet_sensors ${_offline})
  endforeach()
  foreach(stage IN ITEMS raycast simulator docking_run)
    rackdet_add_gtest(${stage}_test SOURCES test/sim/${stage}_test.cc LIBS rackdet_sim ${_offline})
  endforeach()
  foreach(stage IN ITEMS cascade_trainer reference_views)
    rackdet_add_gtest(${stage}_test SOURCES test/train/${stage}_test.cc LIBS rackdet_train ${_offline})
  endforeach()
  foreach(stage IN ITEMS tracker odometry_gate)
    rackdet_add_gtest(${stage}_test SOURCES test/track/${stage}_test.cc LIBS rackdet_track ${_offline})
  endforeach()
  foreach(stage IN ITEMS metrics crb svg)
    rackdet_add_gtest(${stage}_test SOURCES test/eval/${stage}_test.cc LIBS rackdet_eval ${_offline})
  endforeach()
  rackdet_add_gtest(protocol_test SOURCES test/protocol/protocol_test.cc LIBS rackdet_daemon)
  rackdet_add_gtest(config_test SOURCES test/config/config_test.cc LIBS rackdet_config rackdet_cli)
  rackdet_add_gtest(rackdet_cli_tests SOURCES test/cli/cli_test.cc LIBS rackdet_cli)
  target_compile_definitions(rackdet_cli_tests PRIVATE
    RACKDET_CLI_BINARY="$<TARGET_FILE:rackdet>")
  add_dependencies(rackdet_cli_tests rackdet)
  rackdet_add_gtest(regress_test SOURCES test/cli/regress_test.cc LIBS rackdet_cli)
  target_compile_definitions(regress_test PRIVATE RACKDET_CLI_BINARY="$<TARGET_FILE:rackdet>")
  add_dependencies(regress_test rackdet)
  # The daemon with a fake detector (and a fake timed input), for the loop's integration tests.
  add_executable(rackdetd_fake test/daemon/daemon_fake_main.cc)
  target_link_libraries(rackdetd_fake PRIVATE rackdet_daemon)
  target_include_directories(rackdetd_fake PRIVATE ${PROJECT_SOURCE_DIR}/test)
  rackdet_set_warnings(rackdetd_fake)
  rackdet_add_gtest(daemon_test SOURCES test/daemon/daemon_test.cc LIBS rackdet_daemon rackdet_sim)
  target_compile_definitions(daemon_test PRIVATE
    RACKDET_DAEMON_BINARY="$<TARGET_FILE:rackdetd>"
    RACKDET_FAKE_DAEMON_BINARY="$<TARGET_FILE:rackdetd_fake>"
    RACKDET_TEST_EMULATOR="${CMAKE_CROSSCOMPILING_EMULATOR}"
    RACKDET_CLI_BINARY="$<TARGET_FILE:rackdet>")
  add_dependencies(daemon_test rackdetd rackdetd_fake rackdet)
  # The tracker in rackdetd: [tracking], odometry, tracks, against the real detector.
  rackdet_add_gtest(daemon_track_test SOURCES test/daemon/daemon_track_test.cc
    LIBS rackdet_daemon rackdet_sim)
  target_compile_definitions(daemon_track_test PRIVATE
    RACKDET_DAEMON_BINARY="$<TARGET_FILE:rackdetd>"
    RACKDET_FAKE_DAEMON_BINARY="$<TARGET_FILE:rackdetd_fake>"
    RACKDET_TEST_EMULATOR="${CMAKE_CROSSCOMPILING_EMULATOR}")
  add_dependencies(daemon_track_test rackdetd rackdetd_fake)
  # Sensors, clients and the host misbehaving, against rackdetd_fake.
  rackdet_add_gtest(daemon_fault_test SOURCES test/daemon/daemon_fault_test.cc LIBS rackdet_daemon rackdet_sim)
  target_compile_definitions(daemon_fault_test PRIVATE
    RACKDET_FAKE_DAEMON_BINARY="$<TARGET_FILE:rackdetd_fake>"
    RACKDET_TEST_EMULATOR="${CMAKE_CROSSCOMPILING_EMULATOR}")
  add_dependencies(daemon_fault_test rackdetd_fake)
endif()

if(RACKDET_BUILD_BENCHMARKS AND NOT CMAKE_CROSSCOMPILING)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(rackdet_stage_bench test/bench/stage_bench.cc)
    target_link_libraries(rackdet_stage_bench PRIVATE rackdet_formats rackdet_sim rackdet_train
      benchmark::benchmark)
    target_include_directories(rackdet_stage_bench PRIVATE ${PROJECT_SOURCE_DIR}/test)
    target_compile_definitions(rackdet_stage_bench PRIVATE RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    # The socket messages: EncodeDetection per scan (and nlohmann-json's dump beside it),
    # ParseRequest per client line.
    add_executable(rackdet_protocol_bench test/bench/protocol_bench.cc)
    target_link_libraries(rackdet_protocol_bench PRIVATE rackdet_protocol benchmark::benchmark
      nlohmann_json::nlohmann_json)
    rackdet_set_warnings(rackdet_protocol_bench)
  endif()
endif()

# OpenCV is linked by no library or program of rackdet (README, "OpenCV": measured, and
# why); this benchmark alone compares its image operations with ours.
if(RACKDET_BUILD_BENCHMARKS AND NOT CMAKE_CROSSCOMPILING AND benchmark_FOUND)
  find_package(OpenCVModules QUIET)
  if(OpenCVModules_FOUND)
    add_executable(rackdet_opencv_bench test/bench/opencv_bench.cc)
    target_link_libraries(rackdet_opencv_bench PRIVATE rackdet_detect OpenCV::imgproc benchmark::benchmark)
  endif()
endif()

if(RACKDET_BUILD_FUZZERS)
  # One libFuzzer binary per input surface; scripts/fuzz.sh builds the seeds and runs them.
  add_custom_target(rackdet_fuzzers)
  foreach(reader IN ITEMS scan_log rosbag_reader carmen_reader scip2 cola_a rack_model
      reference_io cascade_io)
    rackdet_add_fuzzer(${reader}_fuzz LIBS rackdet_formats rackdet_sensors)
  endforeach()
  rackdet_add_fuzzer(config_fuzz LIBS rackdet_config)
  rackdet_add_fuzzer(protocol_fuzz LIBS rackdet_protocol)
  # The whole detector on arbitrary scans, with the bundled models of models/ (formats
  # brings detect and core).
  rackdet_add_fuzzer(detector_fuzz LIBS rackdet_formats)
  target_compile_definitions(detector_fuzz PRIVATE RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Writes the generated seeds (small bags, SCIP 2.0 and CoLa-A sessions, encoded scans)
  # into a directory.
  add_executable(rackdet_fuzz_seeds test/fuzz/make_seeds.cc)
  target_link_libraries(rackdet_fuzz_seeds PRIVATE rackdet_formats rackdet_sensors rackdet_sim
    BZip2::BZip2 LZ4::LZ4)
  target_include_directories(rackdet_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/test)
  # detector_fuzz's seeds start from the first scans of two logs of data/scans.
  target_compile_definitions(rackdet_fuzz_seeds PRIVATE RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rackdet_set_warnings(rackdet_fuzz_seeds)
  add_dependencies(rackdet_fuzzers rackdet_fuzz_seeds)
endif()

include(RackdetInstall)
