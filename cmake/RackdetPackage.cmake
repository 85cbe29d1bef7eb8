# CPack: Debian packages for the host (amd64) and the i.MX6Q (armhf, from the cross build).
#   cpack --config <build>/CPackConfig.cmake -B <build>/packages
# gives rackdet_<version>_<arch>.deb (runtime) and rackdet-dev_<version>_<arch>.deb.
# (The synopsis line of both is CPACK_PACKAGE_DESCRIPTION_SUMMARY, the project's
# DESCRIPTION; CPack puts it before the component descriptions below.)
# The runtime package's dependencies are computed by dpkg-shlibdeps from the binaries'
# NEEDED entries (for armhf through the cross objdump and the :armhf libraries' shlibs).
set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "rackdet")
set(CPACK_PACKAGE_VENDOR "rackdet developers")
set(CPACK_PACKAGE_CONTACT "rackdet developers <rackdet@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEBIAN_FILE_NAME "DEB-DEFAULT")
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_PRIORITY "optional")
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "https://example.invalid/rackdet")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
# Binaries stripped (dpkg-shlibdeps and the cross strip see the same NEEDED entries).
set(CPACK_STRIP_FILES ON)

if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "armhf")
else()
  execute_process(COMMAND dpkg --print-architecture OUTPUT_VARIABLE _arch
    OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "${_arch}")
endif()

set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME "rackdet")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
# The maintainer scripts use these (both are in every Debian systemd installation).
set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS "init-system-helpers (>= 1.54), passwd")
string(CONCAT CPACK_DEBIAN_RUNTIME_DESCRIPTION
  "rackdetd reads 2-D LiDAR scans (Hokuyo SCIP 2.0, SICK CoLa-A or a recorded log),\n"
  "finds racks with a rotation template matcher, a Haar/AdaBoost cascade and\n"
  "multi-reference ICP, and publishes their poses on a UNIX socket. rackdet is the\n"
  "command-line tool: replay, evaluate, benchmark, train, render.")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_CONTROL_EXTRA
  "${PROJECT_SOURCE_DIR}/cmake/debian/conffiles"
  "${PROJECT_SOURCE_DIR}/cmake/debian/postinst"
  "${PROJECT_SOURCE_DIR}/cmake/debian/prerm"
  "${PROJECT_SOURCE_DIR}/cmake/debian/postrm")

set(CPACK_DEBIAN_DEV_PACKAGE_NAME "rackdet-dev")
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION "libdevel")
# Headers and static libraries: what their users compile and link against (not computable
# from ELF files).
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
  "libeigen3-dev, libflann-dev, zlib1g-dev, libbz2-dev, liblz4-dev, libtomlplusplus-dev")
string(CONCAT CPACK_DEBIAN_DEV_DESCRIPTION
  "Headers, static libraries and the CMake package of rackdet:\n"
  "find_package(rackdet) gives one static library per layer: rackdet::core, ::detect\n"
  "(the detector's stages), ::formats (scan logs, ROS bags, CARMEN logs, model files),\n"
  "::sensors (SCIP 2.0, CoLa-A), ::sim, ::train, ::eval, ::protocol and ::config.")

set(CPACK_COMPONENT_RUNTIME_DISPLAY_NAME "rackdet")
set(CPACK_COMPONENT_DEV_DISPLAY_NAME "rackdet-dev")
include(CPack)
