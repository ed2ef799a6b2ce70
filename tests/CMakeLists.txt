# One GoogleTest executable per layer (tests/<layer>/*.cpp), plus shell tests of the CLI
# (tests/cli/*.sh). Test data: tests/data (small, tracked) and data/.
include(GoogleTest)
set(MFDC_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")
set(MFDC_DATA_DIR "${PROJECT_SOURCE_DIR}/data")

foreach(layer core solvers graphs)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*.cpp)
  if(sources)
    add_executable(${layer}_tests ${sources})
    target_link_libraries(${layer}_tests PRIVATE mfdc_${layer} GTest::gtest GTest::gtest_main mfdc_warnings)
    target_compile_definitions(${layer}_tests PRIVATE
      MFDC_TEST_DATA_DIR="${MFDC_TEST_DATA_DIR}" MFDC_DATA_DIR="${MFDC_DATA_DIR}")
    gtest_discover_tests(${layer}_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endforeach()

file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${cli_tests})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script} $<TARGET_FILE:mfdc> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli.${name} PROPERTIES TIMEOUT 900)
endforeach()
