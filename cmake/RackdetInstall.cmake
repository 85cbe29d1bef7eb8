# Installation layout, the exported CMake package and the Debian packages.
#
#   cmake --install build/host-release --prefix /usr     the layout below
#   cpack --config build/host-release/CPackConfig.cmake  rackdet_<v>_<arch>.deb, rackdet-dev_...
#
# Two components: "runtime" (the rackdet package: programs, configuration, models, unit,
# documentation) and "dev" (rackdet-dev: headers, static libraries, the CMake package that
# gives rackdet::core, rackdet::detect, rackdet::formats, ... to integrators).
include(CMakePackageConfigHelpers)

set(RACKDET_DATA_DESTINATION "${CMAKE_INSTALL_DATADIR}/rackdet")
set(RACKDET_DOC_DESTINATION "${CMAKE_INSTALL_DATADIR}/doc/rackdet")
set(RACKDET_CMAKE_DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/rackdet")
# The configuration: /etc/rackdet for the /usr prefix (the packages; GNUInstallDirs' special
# case), else <prefix>/etc/rackdet, relative so that `cmake --install --prefix` is obeyed.
# Its models_dir is then relative too (resolved against the config file's directory).
if(CMAKE_INSTALL_FULL_SYSCONFDIR STREQUAL "/etc")
  set(RACKDET_SYSCONF_DESTINATION "/etc/rackdet")
  set(RACKDET_CONFIG_MODELS_DIR "${CMAKE_INSTALL_FULL_DATADIR}/rackdet/models")
else()
  set(RACKDET_SYSCONF_DESTINATION "${CMAKE_INSTALL_SYSCONFDIR}/rackdet")
  file(RELATIVE_PATH RACKDET_CONFIG_MODELS_DIR "${CMAKE_INSTALL_FULL_SYSCONFDIR}/rackdet"
    "${CMAKE_INSTALL_FULL_DATADIR}/rackdet/models")
endif()
# The unit goes below the prefix (/usr/lib/systemd/system for the packages), where systemd
# looks for vendor units.
set(RACKDET_UNIT_DESTINATION "lib/systemd/system")
set(RACKDET_SYSUSERS_DESTINATION "lib/sysusers.d")

# --- Files generated from their source-tree versions, with the installed paths filled in.
# The source tree's config/rackdetd.toml runs the demo on a bundled recording with the
# checkout's models; the installed one points at the installed models and at a sensor the
# integrator sets (the UST-10LX's factory address), so nothing runs until it is edited.
set(_config_in "${PROJECT_SOURCE_DIR}/config/rackdetd.toml")
set(_unit_in "${PROJECT_SOURCE_DIR}/systemd/rackdetd.service")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_config_in}" "${_unit_in}")
file(READ "${_config_in}" _config)
set(_uri_line "uri = \"scip2://192.168.0.10:10940\"")
string(REGEX REPLACE "\nuri = [^\n]*" "\n${_uri_line}" _config "${_config}")
string(REGEX REPLACE "\nmodels_dir = [^\n]*"
  "\nmodels_dir = \"${RACKDET_CONFIG_MODELS_DIR}\"" _config "${_config}")
string(REPLACE "rackdetd --check-config config/rackdetd.toml"
  "rackdetd --check-config ${CMAKE_INSTALL_FULL_SYSCONFDIR}/rackdet/rackdetd.toml" _config "${_config}")
if(NOT _config MATCHES "\n${_uri_line}" OR NOT _config MATCHES "\nmodels_dir = \"${RACKDET_CONFIG_MODELS_DIR}\"")
  message(FATAL_ERROR "config/rackdetd.toml: expected 'uri = ...' and 'models_dir = ...' lines "
    "to rewrite for installation")
endif()
file(GENERATE OUTPUT "${PROJECT_BINARY_DIR}/install/rackdetd.toml" CONTENT "${_config}")

file(READ "${_unit_in}" _unit)
string(REPLACE "/usr/bin/rackdetd" "${CMAKE_INSTALL_FULL_BINDIR}/rackdetd" _unit "${_unit}")
string(REPLACE "/etc/rackdet" "${CMAKE_INSTALL_FULL_SYSCONFDIR}/rackdet" _unit "${_unit}")
string(REPLACE "/usr/share/doc/rackdet" "${CMAKE_INSTALL_FULL_DATADIR}/doc/rackdet" _unit "${_unit}")
file(GENERATE OUTPUT "${PROJECT_BINARY_DIR}/install/rackdetd.service" CONTENT "${_unit}")

# --- runtime
install(TARGETS rackdet rackdetd RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}" COMPONENT runtime)
install(FILES "${PROJECT_BINARY_DIR}/install/rackdetd.toml"
  DESTINATION "${RACKDET_SYSCONF_DESTINATION}" COMPONENT runtime)
install(FILES "${PROJECT_BINARY_DIR}/install/rackdetd.service"
  DESTINATION "${RACKDET_UNIT_DESTINATION}" COMPONENT runtime)
install(FILES cmake/package/sysusers-rackdet.conf RENAME rackdet.conf
  DESTINATION "${RACKDET_SYSUSERS_DESTINATION}" COMPONENT runtime)
install(DIRECTORY models/ DESTINATION "${RACKDET_DATA_DESTINATION}/models" COMPONENT runtime
  FILES_MATCHING PATTERN "*.rack" PATTERN "*.cascade" PATTERN "*.refs" PATTERN "README.md")
install(FILES docs/protocol.md README.md DESTINATION "${RACKDET_DOC_DESTINATION}" COMPONENT runtime)
install(FILES docs/examples/client.py docs/examples/client.cc
  DESTINATION "${RACKDET_DOC_DESTINATION}/examples" COMPONENT runtime)

# --- dev: every library layer (rackdet::core, rackdet::detect, ...) with its headers; the
# applications' layers (daemon, cli) are not libraries for others and are not installed.
foreach(_layer IN LISTS RACKDET_INSTALLED_LAYERS)
  install(TARGETS rackdet_${_layer} EXPORT rackdetTargets
    ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT dev
    LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT dev)
  install(DIRECTORY include/rackdet/${_layer} DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/rackdet"
    COMPONENT dev FILES_MATCHING PATTERN "*.h")
endforeach()
install(FILES "${PROJECT_BINARY_DIR}/generated/include/rackdet/version.h"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/rackdet" COMPONENT dev)
install(EXPORT rackdetTargets NAMESPACE rackdet:: DESTINATION "${RACKDET_CMAKE_DESTINATION}"
  COMPONENT dev)
configure_package_config_file(cmake/package/rackdetConfig.cmake.in
  "${PROJECT_BINARY_DIR}/install/rackdetConfig.cmake"
  INSTALL_DESTINATION "${RACKDET_CMAKE_DESTINATION}")
write_basic_package_version_file("${PROJECT_BINARY_DIR}/install/rackdetConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
# The static libraries' private dependencies are found again by the same find modules.
install(FILES
  "${PROJECT_BINARY_DIR}/install/rackdetConfig.cmake"
  "${PROJECT_BINARY_DIR}/install/rackdetConfigVersion.cmake"
  cmake/FindFLANNHeaders.cmake cmake/FindLZ4.cmake
  DESTINATION "${RACKDET_CMAKE_DESTINATION}" COMPONENT dev)

include(RackdetPackage)
