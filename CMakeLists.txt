cmake_minimum_required(VERSION 3.25)
project(ioct VERSION 0.1.0 DESCRIPTION "iOCT-guided robotic subretinal injection" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Every executable lands in <build dir>/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

option(IOCT_BUILD_TESTS "Build doctest unit and integration tests" ON)
option(IOCT_BUILD_BENCHMARKS "Build Google Benchmark programs" ON)
option(IOCT_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
# Warnings are errors in our code (ON, as in CI); OFF to build with a newer compiler that warns more.
option(IOCT_WERROR "Treat compiler warnings in our code as errors (-Werror)" ON)
option(IOCT_FUZZ_ONLY "Build only what the fuzz targets need (proto/, hal/, host/'s readers)" OFF)
# The real OCT recordings (README.md, "Data"): tests and benchmarks that read them skip with the reason
# when a file is absent. Point it at an empty folder to see those skips.
set(IOCT_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Folder of the real OCT recordings")
set(IOCT_SANITIZE "" CACHE STRING "Sanitizers for the whole build: '', 'address,undefined' or 'thread'")

if(IOCT_SANITIZE)
  add_compile_options(-fsanitize=${IOCT_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${IOCT_SANITIZE})
endif()

# Fuzz builds: every library the targets link carries libFuzzer's coverage counters, or the fuzzer
# would only see the edges of its own small source file.
if(IOCT_BUILD_FUZZERS)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(IoctTargets)

# Dependencies: Debian 12 packages only (tools/debian-packages.txt). Nothing is downloaded.
find_package(Protobuf REQUIRED)
find_package(Threads REQUIRED)
if(IOCT_BUILD_TESTS)
  find_package(doctest REQUIRED)
  include(doctest)
  enable_testing()
endif()

add_subdirectory(proto)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
if(IOCT_FUZZ_ONLY)
  # The host's readers of outside bytes (ioct_host_io) need only OpenCV's core module, the models' sidecar
  # target imgproc too; the CANopen target needs the drivers and the drive simulator's library, the
  # configuration target the firmware library.
  find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc)
  find_package(nlohmann_json 3 REQUIRED)
  add_subdirectory(hal)
  add_subdirectory(drivers)
  add_subdirectory(firmware)
  add_subdirectory(host)
  add_subdirectory(tools/drive_sim)
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs dnn highgui)
find_package(nlohmann_json 3 REQUIRED)
if(IOCT_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
# Optional: the libtorch segmenter (issue 4). Debian's libtorch-dev gives a CPU build.
find_package(Torch QUIET)

add_subdirectory(hal)
add_subdirectory(drivers)
add_subdirectory(firmware)
add_subdirectory(host)
add_subdirectory(tools)
add_subdirectory(tests)
