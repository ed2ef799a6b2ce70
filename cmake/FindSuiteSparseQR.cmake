# Finds SuiteSparseQR and CHOLMOD. Debian's SuiteSparse 5.12 ships no CMake package of its own,
# so headers and libraries are located directly.
# Defines SuiteSparse::SPQR and SuiteSparse::CHOLMOD (imported targets).
find_path(SuiteSparseQR_INCLUDE_DIR SuiteSparseQR.hpp PATH_SUFFIXES suitesparse)
find_library(SuiteSparseQR_SPQR_LIBRARY spqr)
find_library(SuiteSparseQR_CHOLMOD_LIBRARY cholmod)
find_library(SuiteSparseQR_CONFIG_LIBRARY suitesparseconfig)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(SuiteSparseQR REQUIRED_VARS SuiteSparseQR_INCLUDE_DIR
  SuiteSparseQR_SPQR_LIBRARY SuiteSparseQR_CHOLMOD_LIBRARY SuiteSparseQR_CONFIG_LIBRARY)
if(SuiteSparseQR_FOUND AND NOT TARGET SuiteSparse::CHOLMOD)
  add_library(SuiteSparse::CHOLMOD UNKNOWN IMPORTED)
  set_target_properties(SuiteSparse::CHOLMOD PROPERTIES
    IMPORTED_LOCATION "${SuiteSparseQR_CHOLMOD_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${SuiteSparseQR_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${SuiteSparseQR_CONFIG_LIBRARY}")
  add_library(SuiteSparse::SPQR UNKNOWN IMPORTED)
  set_target_properties(SuiteSparse::SPQR PROPERTIES
    IMPORTED_LOCATION "${SuiteSparseQR_SPQR_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${SuiteSparseQR_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "SuiteSparse::CHOLMOD")
endif()
mark_as_advanced(SuiteSparseQR_INCLUDE_DIR SuiteSparseQR_SPQR_LIBRARY SuiteSparseQR_CHOLMOD_LIBRARY
                 SuiteSparseQR_CONFIG_LIBRARY)
