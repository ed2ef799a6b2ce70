# One GoogleTest executable per layer (tests/<layer>/*.cpp), plus shell tests of the CLI
# (tests/cli/*.sh). Test data: tests/data (small, tracked) and data/.
include(GoogleTest)
set(MFDC_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")
set(MFDC_DATA_DIR "${PROJECT_SOURCE_DIR}/data")

# MFDC_TEST_LAYERS: the layers whose suites are built and registered (CI's sanitizer pass: core).
set(MFDC_TEST_LAYERS "core;solvers;graphs" CACHE STRING "Layers whose GoogleTest suites are built")
foreach(layer ${MFDC_TEST_LAYERS})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*.cpp)
  if(sources)
    add_executable(${layer}_tests ${sources})
    target_link_libraries(${layer}_tests PRIVATE mfdc_${layer} GTest::gtest GTest::gtest_main mfdc_warnings)
    target_compile_definitions(${layer}_tests PRIVATE
      MFDC_TEST_DATA_DIR="${MFDC_TEST_DATA_DIR}" MFDC_DATA_DIR="${MFDC_DATA_DIR}")
    gtest_discover_tests(${layer}_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endforeach()

# The near/far kernel built on core/simd.h's portable fallback (no vector extensions), compared
# with the library's vector build: a target of its own, as the macro must hold for the whole
# translation unit (a unity batch would share it with the layer's other tests).
if("graphs" IN_LIST MFDC_TEST_LAYERS)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/portable/*.cpp)
  add_executable(portable_tests ${sources})
  target_link_libraries(portable_tests PRIVATE mfdc_graphs GTest::gtest GTest::gtest_main mfdc_warnings)
  target_compile_definitions(portable_tests PRIVATE MFDC_NO_VECTOR_EXTENSIONS)
  gtest_discover_tests(portable_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

if(MFDC_BUILD_CLI)
  file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
endif()
foreach(script ${cli_tests})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script} $<TARGET_FILE:mfdc> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli.${name} PROPERTIES TIMEOUT 900)
endforeach()

# The distributed layer's tests run as one program on 2 ranks (oversubscribed: a 2-core machine
# may have other work; as root Open MPI needs to be told). LeakSanitizer is off for them: the MPI
# library keeps allocations until exit.
if(MFDC_MPI)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/distributed/*.cpp)
  add_executable(distributed_tests ${sources})
  target_link_libraries(distributed_tests PRIVATE mfdc_distributed GTest::gtest mfdc_warnings)
  target_compile_definitions(distributed_tests PRIVATE
    MFDC_TEST_DATA_DIR="${MFDC_TEST_DATA_DIR}" MFDC_DATA_DIR="${MFDC_DATA_DIR}")
  set(MFDC_MPIEXEC_FLAGS --oversubscribe)
  execute_process(COMMAND id -u OUTPUT_VARIABLE MFDC_UID OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(MFDC_UID STREQUAL "0")
    list(APPEND MFDC_MPIEXEC_FLAGS --allow-run-as-root)
  endif()
  add_test(NAME distributed.mpi2
           COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} 2 ${MFDC_MPIEXEC_FLAGS} $<TARGET_FILE:distributed_tests>)
  set_tests_properties(distributed.mpi2 PROPERTIES TIMEOUT 600
                       ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0;OMP_NUM_THREADS=1")
endif()
# Command-line runs over 2 ranks (scripts in tests/distributed/, registered only with MPI):
#   bash SCRIPT <mfdc> <repo> <mpiexec> <flags...>
if(MFDC_MPI AND MFDC_BUILD_CLI)
  file(GLOB mpi_cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/distributed/*.sh)
  foreach(script ${mpi_cli_tests})
    get_filename_component(name ${script} NAME_WE)
    add_test(NAME distributed.${name}
             COMMAND bash ${script} $<TARGET_FILE:mfdc> ${PROJECT_SOURCE_DIR} ${MPIEXEC_EXECUTABLE} ${MFDC_MPIEXEC_FLAGS})
    set_tests_properties(distributed.${name} PROPERTIES TIMEOUT 900
                         ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0;OMP_NUM_THREADS=1")
  endforeach()
endif()

# The mutation campaign's driver (scripts/mutation-campaign): one file of the standard library
# only, so it is cheap to build with the command line it runs.
if(MFDC_BUILD_CLI)
  add_executable(mfdc_mutate mutation/mfdc_mutate.cpp)
  target_link_libraries(mfdc_mutate PRIVATE mfdc_warnings)
endif()
