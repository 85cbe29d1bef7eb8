# FLANN's C++ k-d tree is header-only. Debian's libflann-dev cannot be installed for armhf
# beside the host's, but its headers are architecture-independent; with lz4 (which FLANN's
# serialization includes) they build for both. Defines FLANN::headers.
find_path(FLANN_INCLUDE_DIR flann/flann.hpp)
find_path(LZ4_INCLUDE_DIR lz4.h)
find_library(LZ4_LIBRARY NAMES lz4)

include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(FLANNHeaders
  REQUIRED_VARS FLANN_INCLUDE_DIR LZ4_INCLUDE_DIR LZ4_LIBRARY)

if(FLANNHeaders_FOUND AND NOT TARGET FLANN::headers)
  add_library(FLANN::headers INTERFACE IMPORTED)
  set_target_properties(FLANN::headers PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${FLANN_INCLUDE_DIR};${LZ4_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${LZ4_LIBRARY}")
endif()
mark_as_advanced(FLANN_INCLUDE_DIR LZ4_INCLUDE_DIR LZ4_LIBRARY)
