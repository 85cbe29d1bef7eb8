# RACKDET_SANITIZE: build every rackdet target (libraries, executables, tests) with the
# compiler's sanitizers. Values: "" (off), "address,undefined", "thread".
#
# The flags go on the whole build (CMAKE_CXX_FLAGS and the linker flags) rather than per
# target so nothing can be left out: the daemon tests start rackdetd, rackdetd_fake and
# rackdet as child processes, and a race or overflow in those must be caught as well.
# Libraries from Debian (OpenCV, zlib, ...) are not instrumented; ASan and UBSan do not need
# them to be, TSan cannot see their memory accesses (see scripts/sanitize.sh for what that
# means for OpenCV's own thread pool).
set(RACKDET_SANITIZE "" CACHE STRING
  "Sanitizers for every rackdet target: empty, address,undefined, or thread")
set_property(CACHE RACKDET_SANITIZE PROPERTY STRINGS "" "address,undefined" "thread")

if(RACKDET_SANITIZE STREQUAL "")
  return()
endif()
if(NOT RACKDET_SANITIZE MATCHES "^(address,undefined|thread)$")
  message(FATAL_ERROR "RACKDET_SANITIZE='${RACKDET_SANITIZE}': expected empty, "
    "'address,undefined' or 'thread'")
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "^(GNU|Clang)$")
  message(FATAL_ERROR "RACKDET_SANITIZE needs GCC or Clang, not ${CMAKE_CXX_COMPILER_ID}")
endif()
if(CMAKE_CROSSCOMPILING)
  # The sanitizer runtimes are host-only here, and qemu-arm-static cannot run ASan's
  # shadow-memory layout anyway.
  message(FATAL_ERROR "RACKDET_SANITIZE is for host builds, not cross builds")
endif()

# -fno-sanitize-recover=all: a UBSan finding aborts the process, so the test fails instead
# of printing a line nobody reads. -fno-omit-frame-pointer: whole stacks in the reports.
set(_rackdet_sanitize_flags "-fsanitize=${RACKDET_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer")
if(RACKDET_SANITIZE STREQUAL "address,undefined")
  # float->int conversions that overflow are UB too; GCC and Clang leave it out of
  # -fsanitize=undefined.
  string(APPEND _rackdet_sanitize_flags " -fsanitize=float-cast-overflow")
endif()
string(APPEND CMAKE_CXX_FLAGS " ${_rackdet_sanitize_flags}")
string(APPEND CMAKE_EXE_LINKER_FLAGS " ${_rackdet_sanitize_flags}")
string(APPEND CMAKE_SHARED_LINKER_FLAGS " ${_rackdet_sanitize_flags}")
message(STATUS "rackdet: sanitizers ${RACKDET_SANITIZE}")
unset(_rackdet_sanitize_flags)
