# Finds DSDP 5 (semidefinite programming), which Debian ships without a CMake package.
# Defines DSDP::DSDP.
find_path(DSDP_INCLUDE_DIR dsdp5.h PATH_SUFFIXES dsdp)
find_library(DSDP_LIBRARY dsdp)
find_package(LAPACK REQUIRED)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(DSDP REQUIRED_VARS DSDP_INCLUDE_DIR DSDP_LIBRARY)
if(DSDP_FOUND AND NOT TARGET DSDP::DSDP)
  add_library(DSDP::DSDP UNKNOWN IMPORTED)
  set_target_properties(DSDP::DSDP PROPERTIES
    IMPORTED_LOCATION "${DSDP_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${DSDP_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${LAPACK_LIBRARIES}")
endif()
mark_as_advanced(DSDP_INCLUDE_DIR DSDP_LIBRARY)
