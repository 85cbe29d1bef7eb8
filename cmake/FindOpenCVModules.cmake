# Finds OpenCV core and imgproc (for test/bench/opencv_bench.cc only: no rackdet library
# or program links OpenCV) without OpenCV's own CMake
# package, which Debian ships only in the libopencv-dev metapackage (it pulls in modules
# that cannot be installed for armhf beside amd64). Works for the host and, through the
# toolchain's find-root settings, for Debian multiarch cross builds.
#
# Defines the imported targets OpenCV::core, OpenCV::imgproc and the variable
# OpenCVModules_FOUND.

find_path(OpenCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
# cvconfig.h is architecture-specific; Debian puts it under the multiarch include dir.
find_path(OpenCV_CONFIG_INCLUDE_DIR opencv2/cvconfig.h
  PATH_SUFFIXES opencv4 ${CMAKE_LIBRARY_ARCHITECTURE}/opencv4)

set(_opencv_required_vars OpenCV_INCLUDE_DIR)
foreach(_module core imgproc)
  find_library(OpenCV_${_module}_LIBRARY NAMES opencv_${_module})
  list(APPEND _opencv_required_vars OpenCV_${_module}_LIBRARY)
endforeach()

include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(OpenCVModules REQUIRED_VARS ${_opencv_required_vars})

if(OpenCVModules_FOUND)
  set(_opencv_includes ${OpenCV_INCLUDE_DIR})
  if(OpenCV_CONFIG_INCLUDE_DIR)
    list(APPEND _opencv_includes ${OpenCV_CONFIG_INCLUDE_DIR})
  endif()
  list(REMOVE_DUPLICATES _opencv_includes)
  foreach(_module core imgproc)
    if(NOT TARGET OpenCV::${_module})
      add_library(OpenCV::${_module} UNKNOWN IMPORTED)
      set_target_properties(OpenCV::${_module} PROPERTIES
        IMPORTED_LOCATION "${OpenCV_${_module}_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${_opencv_includes}")
    endif()
  endforeach()
  set_property(TARGET OpenCV::imgproc APPEND PROPERTY INTERFACE_LINK_LIBRARIES OpenCV::core)
endif()
mark_as_advanced(OpenCV_INCLUDE_DIR OpenCV_CONFIG_INCLUDE_DIR)
