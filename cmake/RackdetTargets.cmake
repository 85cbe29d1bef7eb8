# One place for the compile options every rackdet target gets.
function(rackdet_set_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wconversion -Wno-sign-conversion>
    # GCC notes an ABI change of GCC 7.1 on every armhf vector of doubles; not actionable.
    $<$<AND:$<CXX_COMPILER_ID:GNU>,$<BOOL:${CMAKE_CROSSCOMPILING}>>:-Wno-psabi>)
  # FLANN headers are not -Wconversion clean; they are system headers here.
endfunction()

# rackdet_add_gtest(NAME SOURCES... LIBS ...): a GoogleTest binary whose tests CTest lists
# one by one. Discovery runs at test time, so it works under CMAKE_CROSSCOMPILING_EMULATOR.
function(rackdet_add_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/test ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${name} PRIVATE
    RACKDET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RACKDET_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  rackdet_set_warnings(${name})
  # LABELS: the binary's name, so a test preset can pick whole binaries (host-tsan does).
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
    PROPERTIES TIMEOUT 600 LABELS ${name})
endfunction()

# rackdet_add_layer(NAME [NOT_INSTALLED] SOURCES ... [PUBLIC ...] [PRIVATE ...]): the
# static library rackdet_NAME (alias rackdet::NAME) of one layer. Its public headers are
# include/rackdet/NAME/; src/ is a private include root (src/NAME/internal/, and the
# applications' private headers). Layers are installed unless NOT_INSTALLED.
set(RACKDET_INSTALLED_LAYERS "" CACHE INTERNAL "")
function(rackdet_add_layer name)
  cmake_parse_arguments(ARG "NOT_INSTALLED" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(rackdet_${name} STATIC ${ARG_SOURCES})
  add_library(rackdet::${name} ALIAS rackdet_${name})
  target_include_directories(rackdet_${name}
    PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
      $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated/include>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  if(ARG_NOT_INSTALLED)
    # The applications' headers live in src/<layer>/; their tests include them from there.
    target_include_directories(rackdet_${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>)
  else()
    set(RACKDET_INSTALLED_LAYERS ${RACKDET_INSTALLED_LAYERS} ${name} CACHE INTERNAL "")
    set_target_properties(rackdet_${name} PROPERTIES EXPORT_NAME ${name})
  endif()
  target_link_libraries(rackdet_${name} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  rackdet_set_warnings(rackdet_${name})
endfunction()
