# One place for the compile options every rackdet target gets.
function(rackdet_set_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wconversion -Wno-sign-conversion>
    # GCC notes an ABI change of GCC 7.1 on every armhf vector of doubles; not actionable.
    $<$<AND:$<CXX_COMPILER_ID:GNU>,$<BOOL:${CMAKE_CROSSCOMPILING}>>:-Wno-psabi>)
  # FLANN and OpenCV headers are not -Wconversion clean; they are system headers here.
endfunction()

# rackdet_add_gtest(NAME SOURCES... LIBS ...): a GoogleTest binary whose tests CTest lists
# one by one. Discovery runs at test time, so it works under CMAKE_CROSSCOMPILING_EMULATOR.
function(rackdet_add_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RACKDET_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  rackdet_set_warnings(${name})
  # LABELS: the binary's name, so a test preset can pick whole binaries (host-tsan does).
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
    PROPERTIES TIMEOUT 600 LABELS ${name})
endfunction()
