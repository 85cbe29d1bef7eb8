# RACKDET_BUILD_FUZZERS: libFuzzer targets (test/fuzz/*_fuzz.cc) for every input surface.
# Clang only. Everything configured after this include, the libraries included, is built
# with -fsanitize=fuzzer-no-link,address,undefined so that the fuzzer sees their coverage
# and the sanitizers check their memory; UBSan does not recover, so a report is a crash
# libFuzzer keeps. Use a build directory of its own (scripts/fuzz.sh does): the normal
# build is unchanged.
if(RACKDET_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RACKDET_BUILD_FUZZERS=ON needs Clang with libFuzzer (Debian: clang-14, "
      "libclang-rt-14-dev), but the C++ compiler is ${CMAKE_CXX_COMPILER_ID} "
      "(${CMAKE_CXX_COMPILER}). Configure a fresh build directory with "
      "-DCMAKE_CXX_COMPILER=clang++, or run scripts/fuzz.sh.")
  endif()
  if(RACKDET_SANITIZE)
    message(FATAL_ERROR "RACKDET_BUILD_FUZZERS=ON instruments the build itself "
      "(address,undefined); leave RACKDET_SANITIZE empty in a fuzzing build directory.")
  endif()
  # Clang's -fsanitize=undefined includes float-cast-overflow (GCC's does not).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# rackdet_add_fuzzer(NAME LIBS ...): test/fuzz/NAME.cc as a libFuzzer binary.
function(rackdet_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${PROJECT_SOURCE_DIR}/test/fuzz/${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/test/fuzz)
  rackdet_set_warnings(${name})
  add_dependencies(rackdet_fuzzers ${name})
endfunction()
