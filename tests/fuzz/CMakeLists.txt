# libFuzzer targets for the readers of outside data (MFDC_FUZZ=ON, clang only; scripts/fuzz builds
# and runs them). Each is built with AddressSanitizer and UBSan; the libraries they link are
# instrumented for coverage (-fsanitize=fuzzer-no-link, set in the top-level CMakeLists.txt).
set(fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
function(mfdc_fuzz_target name)
  add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp ${ARGN})
  target_link_libraries(${name} PRIVATE mfdc_core mfdc_warnings)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${fuzz_flags})
  target_link_options(${name} PRIVATE ${fuzz_flags})
  set_target_properties(${name} PROPERTIES UNITY_BUILD OFF)
endfunction()
mfdc_fuzz_target(fuzz_csv_log)
mfdc_fuzz_target(fuzz_csv_stream)
mfdc_fuzz_target(fuzz_model_json)
mfdc_fuzz_target(fuzz_scenario_json)
mfdc_fuzz_target(fuzz_network_json)
# The edge-list reader and the graph it builds need nothing above core: compiled in here, so
# that fuzzing does not build the solvers.
mfdc_fuzz_target(fuzz_edge_list ${PROJECT_SOURCE_DIR}/graphs/edge_list.cpp ${PROJECT_SOURCE_DIR}/graphs/graph.cpp)
# The command line's option parsing that needs only core (cli/option_parsing.cpp); CLI11 is
# header-only.
mfdc_fuzz_target(fuzz_cli_options ${PROJECT_SOURCE_DIR}/cli/option_parsing.cpp)
target_link_libraries(fuzz_cli_options PRIVATE CLI11::CLI11)
# The gains-file reader and writer (cli/gains_file.cpp), with the graph they build.
mfdc_fuzz_target(fuzz_gains_file ${PROJECT_SOURCE_DIR}/cli/gains_file.cpp ${PROJECT_SOURCE_DIR}/graphs/graph.cpp)
