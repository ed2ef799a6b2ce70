cmake_minimum_required(VERSION 3.20)
project(mfdc VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the engine is numerics-bound and every figure in the docs is from Release.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)

option(MFDC_NATIVE "Optimize for the build machine's CPU (-march=native)" ON)
option(MFDC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MFDC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MFDC_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(MFDC_BUILD_CLI "Build the command-line program (and its tests); CI's sanitizer pass builds the layers only" ON)
# Unity builds compile each target's sources a few at a time in one translation unit, so Eigen,
# Ceres, nlohmann/json and CLI11 are parsed once per batch instead of once per file: a clean build
# (and CI) takes about half as long on two cores. File-local names must therefore be unique
# within a target.
option(MFDC_UNITY_BUILD "Build each target as unity batches" ON)
set(CMAKE_UNITY_BUILD ${MFDC_UNITY_BUILD})
# libFuzzer targets for the readers of outside data (tests/fuzz; scripts/fuzz builds and runs them).
# Clang only; the libraries are instrumented for coverage, the targets add ASan and UBSan.
option(MFDC_FUZZ "Build the libFuzzer targets (clang)" OFF)
if(MFDC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "MFDC_FUZZ=ON needs clang (e.g. CXX=clang++-14), found ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SuiteSparseQR REQUIRED)          # cmake/FindSuiteSparseQR.cmake: SPQR + CHOLMOD
find_package(Ceres REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(FastFloat REQUIRED)
find_package(LAPACK REQUIRED)
find_package(DSDP REQUIRED)                   # cmake/FindDSDP.cmake
if(MFDC_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(MFDC_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

add_library(mfdc_warnings INTERFACE)
# -Wno-psabi: the kernels' 8-wide vector types (core/simd.h) are passed between inline functions of
# one translation unit only, never across a library's interface, so the note that their calling
# convention differs without AVX-512 does not apply.
target_compile_options(mfdc_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter -Wno-psabi)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(mfdc_warnings INTERFACE
                         # GCC 12 false positives inside Eigen's AVX-512 kernels
                         -Wno-maybe-uninitialized
                         # a unity batch #includes .cpp files, whose file-local types GCC then
                         # takes for a header's
                         -Wno-subobject-linkage)
endif()
if(MFDC_NATIVE AND NOT MFDC_SANITIZE)
  target_compile_options(mfdc_warnings INTERFACE -march=native)
endif()
if(MFDC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Layers, each a library that links only the layers below it:
#   core <- solvers <- graphs <- (distributed, with MPI) <- cli
# mfdc_layer(name PUBLIC_DEPS ... PRIVATE_DEPS ...): a static library from <name>/*.cpp, mfdc::<name>
# to the projects that use an installed mfdc (header-only private dependencies are build-only).
function(mfdc_layer name)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp)
  add_library(mfdc_${name} STATIC ${sources})
  add_library(mfdc::${name} ALIAS mfdc_${name})
  set_target_properties(mfdc_${name} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(mfdc_${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/mfdc>)
  target_link_libraries(mfdc_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS} $<BUILD_INTERFACE:mfdc_warnings>)
endfunction()

mfdc_layer(core PUBLIC_DEPS Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX
                PRIVATE_DEPS $<BUILD_INTERFACE:FastFloat::fast_float>)
mfdc_layer(solvers PUBLIC_DEPS mfdc_core
                   PRIVATE_DEPS SuiteSparse::SPQR SuiteSparse::CHOLMOD Ceres::ceres DSDP::DSDP LAPACK::LAPACK)
mfdc_layer(graphs PUBLIC_DEPS mfdc_solvers PRIVATE_DEPS SuiteSparse::CHOLMOD)

# The layers as an installed package: find_package(mfdc) gives mfdc::core, mfdc::solvers and
# mfdc::graphs (static libraries, headers under include/mfdc). Eigen's fixed-size types change
# layout with the instruction set, so a consumer compiles with the instruction set mfdc was
# built with.
if(MFDC_NATIVE AND NOT MFDC_SANITIZE)
  target_compile_options(mfdc_core INTERFACE $<INSTALL_INTERFACE:-march=native>)
endif()
install(TARGETS mfdc_core mfdc_solvers mfdc_graphs EXPORT mfdcTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY core solvers graphs DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mfdc FILES_MATCHING PATTERN "*.h"
        PATTERN internal EXCLUDE)  # graphs/internal (kernels), solvers/internal (CHOLMOD views): the layers' own
set(MFDC_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/mfdc)
install(EXPORT mfdcTargets NAMESPACE mfdc:: DESTINATION ${MFDC_CMAKE_DIR})
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/mfdcConfig.cmake.in ${CMAKE_BINARY_DIR}/mfdcConfig.cmake
                              INSTALL_DESTINATION ${MFDC_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/mfdcConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/mfdcConfig.cmake ${CMAKE_BINARY_DIR}/mfdcConfigVersion.cmake
              cmake/FindSuiteSparseQR.cmake cmake/FindDSDP.cmake
        DESTINATION ${MFDC_CMAKE_DIR})

# MPI, optional: the distributed layer (distributed/, between graphs and the command line), on by
# default when an MPI implementation is found. Without it every command still runs as one process.
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND)
  set(MFDC_MPI_DEFAULT ON)
else()
  set(MFDC_MPI_DEFAULT OFF)
endif()
option(MFDC_MPI "Build the MPI layer (batch and network simulation over ranks)" ${MFDC_MPI_DEFAULT})
if(MFDC_MPI)
  if(NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "MFDC_MPI=ON but no MPI was found (Debian: libopenmpi-dev openmpi-bin)")
  endif()
  # The graph partitioner of the distributed layer (Debian: libmetis-dev).
  find_package(METIS REQUIRED)
  mfdc_layer(distributed PUBLIC_DEPS mfdc_graphs PRIVATE_DEPS MPI::MPI_CXX METIS::METIS)
  set(MFDC_CLI_LAYER mfdc_distributed)
else()
  set(MFDC_CLI_LAYER mfdc_graphs)
endif()

file(GLOB MFDC_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
if(NOT MFDC_MPI)
  list(FILTER MFDC_CLI_SOURCES EXCLUDE REGEX "_distributed\\.cpp$")  # the commands' MPI paths
endif()
if(MFDC_BUILD_CLI)
  # What `mfdc --version` reports: the commit is the one checked out when CMake last configured.
  set(MFDC_GIT_COMMIT "unknown")
  find_package(Git QUIET)
  if(GIT_FOUND)
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                    OUTPUT_VARIABLE commit RESULT_VARIABLE git_status OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    if(git_status EQUAL 0 AND commit)
      set(MFDC_GIT_COMMIT "${commit}")
    endif()
  endif()
  set(MFDC_BUILD_TYPE_NAME "${CMAKE_BUILD_TYPE}")
  if(NOT MFDC_BUILD_TYPE_NAME)
    set(MFDC_BUILD_TYPE_NAME "default")
  endif()
  configure_file(cmake/mfdc_build_info.h.in ${CMAKE_BINARY_DIR}/generated/mfdc_build_info.h @ONLY)
  add_executable(mfdc ${MFDC_CLI_SOURCES})
  target_include_directories(mfdc PRIVATE ${CMAKE_BINARY_DIR}/generated)
  target_link_libraries(mfdc PRIVATE ${MFDC_CLI_LAYER} CLI11::CLI11 mfdc_warnings)
  # The data files the defaults name are found at run time (cli/options.h, DataDir): installed
  # beside the program, or in this source tree for the program in this build tree.
  target_compile_definitions(mfdc PRIVATE "MFDC_DATA_DIR=mfdc::cli::DataDir()"
                             MFDC_SOURCE_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
                             MFDC_BUILD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
                             MFDC_INSTALL_DATA_DIR="${CMAKE_INSTALL_DATADIR}/mfdc")
  if(MFDC_MPI)
    target_compile_definitions(mfdc PRIVATE MFDC_HAVE_MPI=1)
  endif()
  install(TARGETS mfdc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/mfdc)
endif()

if(MFDC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MFDC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(MFDC_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# The canonical systems of scripts/systems-study (built on request: MFDC_BUILD_TARGETS=mfdc_systems).
add_executable(mfdc_systems EXCLUDE_FROM_ALL bench/systems/mfdc_systems.cpp)
target_link_libraries(mfdc_systems PRIVATE mfdc_core mfdc_warnings)
