cmake_minimum_required(VERSION 3.25)
project(phonenav VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(PHONENAV_WERROR "Treat warnings as errors" OFF)
option(PHONENAV_BUILD_TESTS "Build the tests" ON)
option(PHONENAV_BUILD_BENCH "Build the benchmarks" ON)
option(PHONENAV_BUILD_PYTHON "Build the Python module" ON)
option(PHONENAV_BUILD_FUZZ "Build the libFuzzer targets of fuzz/ (clang only; the fuzz preset)" OFF)
set(PHONENAV_ARCH "x86-64-v3" CACHE STRING "Value of -march for Release builds (empty: compiler default)")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
find_library(GEOGRAPHICLIB_LIB NAMES Geographic GeographicLib REQUIRED)
find_path(GEOGRAPHICLIB_INCLUDE GeographicLib/Geocentric.hpp REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG QUIET)
find_path(FAST_FLOAT_INCLUDE fast_float/fast_float.h)
# libzip: the Sensor Logger reader opens the app's .zip export directly (docs/readers.md).
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

set(PHONENAV_WARNINGS -Wall -Wextra -Wpedantic -Wshadow)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 false positives inside libstdc++ string concatenation and yaml-cpp's iterators (GCC bugs 105329,
  # 106199); they fire in system headers after inlining, not in our code.
  list(APPEND PHONENAV_WARNINGS -Wno-restrict -Wno-dangling-pointer -Wno-maybe-uninitialized
       -Wno-psabi)  # the fast predict's 4-double vectors: an ABI note when built without AVX (sanitize preset)
endif()
if(PHONENAV_WERROR)
  list(APPEND PHONENAV_WARNINGS -Werror)
endif()

if(CMAKE_BUILD_TYPE STREQUAL "Release" AND PHONENAV_ARCH)
  add_compile_options(-march=${PHONENAV_ARCH})
endif()

file(GLOB_RECURSE PHONENAV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# The longest files first (make and ninja start them in this order), so that the cores finish together instead of
# one compiling the navigator alone at the end (docs/performance.md, "Build and test time").
foreach(heavy src/navigator.cpp src/smoother.cpp src/studies/field.cpp src/studies/montecarlo.cpp src/batch.cpp)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${heavy})
    list(REMOVE_ITEM PHONENAV_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${heavy})
    list(APPEND PHONENAV_HEAVY_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${heavy})
  endif()
endforeach()
list(PREPEND PHONENAV_SOURCES ${PHONENAV_HEAVY_SOURCES})
add_library(phonenav STATIC ${PHONENAV_SOURCES})
add_library(phonenav::phonenav ALIAS phonenav)
set_target_properties(phonenav PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Unity groups: light files that parse the same heavy headers (Eigen, nlohmann/json, navigator.hpp) compiled as one
# translation unit per group, which parses those headers once (docs/performance.md, "Build and test time"). Only
# files off the filter's arithmetic: the navigator, the smoother, the models, the mechanization, the simulator and
# the estimators stay files of their own, so that no inlining across files changes an output's last bits.
# PHONENAV_UNITY=OFF compiles every file alone (checks that each includes what it uses).
option(PHONENAV_UNITY "Compile the light files in unity groups (faster build)" ON)
if(PHONENAV_UNITY)
  set_target_properties(phonenav PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
  set_source_files_properties(
      src/io/formats_comma2k19.cpp src/io/formats_common.cpp src/io/formats_generic.cpp src/io/formats_gnsslogger.cpp
      src/io/formats_gsdc.cpp src/io/formats_nmea.cpp src/io/formats_rtklib.cpp src/io/formats_rtklibexplorer.cpp
      src/io/formats_sensorlog.cpp src/io/formats_sensorlogger.cpp
      PROPERTIES UNITY_GROUP readers)
  set_source_files_properties(
      src/io/atomic_file.cpp src/io/csv.cpp src/io/csv_stream.cpp src/io/csv_writer.cpp src/io/formats_degrade.cpp
      src/io/trip_formats.cpp src/config.cpp
      PROPERTIES UNITY_GROUP io)
  set_source_files_properties(
      src/studies/field.cpp src/studies/frontend.cpp src/studies/montecarlo.cpp src/studies/outage.cpp
      src/studies/trials.cpp
      PROPERTIES UNITY_GROUP studies)
  set_source_files_properties(
      src/nav_output.cpp src/batch.cpp src/events.cpp src/run.cpp src/trip.cpp src/input_check.cpp
      src/dynamics_check.cpp
      PROPERTIES UNITY_GROUP outputs)
endif()
target_include_directories(phonenav PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(phonenav SYSTEM PUBLIC ${GEOGRAPHICLIB_INCLUDE})
if(FAST_FLOAT_INCLUDE)
  target_include_directories(phonenav SYSTEM PRIVATE ${FAST_FLOAT_INCLUDE})
  target_compile_definitions(phonenav PRIVATE PHONENAV_HAVE_FAST_FLOAT=1)
endif()
target_link_libraries(phonenav PUBLIC Eigen3::Eigen ${GEOGRAPHICLIB_LIB} yaml-cpp nlohmann_json::nlohmann_json
                      PRIVATE PkgConfig::LIBZIP)
target_compile_options(phonenav PRIVATE ${PHONENAV_WARNINGS})
target_compile_definitions(phonenav PUBLIC PHONENAV_VERSION="${PROJECT_VERSION}")

find_package(Threads REQUIRED)
target_link_libraries(phonenav PUBLIC Threads::Threads)

file(GLOB PHONENAV_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(phonenav_cli ${PHONENAV_CLI_SOURCES})
set_target_properties(phonenav_cli PROPERTIES OUTPUT_NAME phonenav)
target_link_libraries(phonenav_cli PRIVATE phonenav::phonenav)
if(TARGET CLI11::CLI11)
  target_link_libraries(phonenav_cli PRIVATE CLI11::CLI11)
endif()
target_compile_options(phonenav_cli PRIVATE ${PHONENAV_WARNINGS})
if(PHONENAV_UNITY)
  # Two groups of the CLI's files (each parses CLI11, studies.hpp and nav_output.hpp once), so both cores share them.
  set_target_properties(phonenav_cli PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 7)
endif()

add_executable(example_streaming examples/streaming.cpp)
target_link_libraries(example_streaming PRIVATE phonenav::phonenav)
target_compile_options(example_streaming PRIVATE ${PHONENAV_WARNINGS})

if(PHONENAV_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PHONENAV_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PHONENAV_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
if(PHONENAV_BUILD_PYTHON AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/python/CMakeLists.txt)
  add_subdirectory(python)
endif()
