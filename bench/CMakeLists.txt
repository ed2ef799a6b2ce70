# Google Benchmark suite: one executable, bench/*.cpp.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(sources)
  add_executable(mfdc_bench ${sources})
  target_link_libraries(mfdc_bench PRIVATE mfdc_graphs benchmark::benchmark benchmark::benchmark_main mfdc_warnings)
  target_compile_definitions(mfdc_bench PRIVATE MFDC_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
endif()
