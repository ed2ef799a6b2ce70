# A project outside mfdc that uses an installed mfdc through find_package (tests/cli/install_cli.sh
# configures it with CMAKE_PREFIX_PATH set to the installation).
cmake_minimum_required(VERSION 3.20)
project(mfdc_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(mfdc 0.1 REQUIRED)
add_executable(identify_one identify_one.cpp)
target_link_libraries(identify_one PRIVATE mfdc::solvers)
