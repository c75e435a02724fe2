# host/: the planning service library (volume, vision pipeline, segmentation, registration, planning,
# the service state machine) and the ioct-host executable. Depends on proto/ only among our parts.
# One concept per host/src/*.cc file; new files are picked up without editing this list.
file(GLOB IOCT_HOST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(FILTER IOCT_HOST_SOURCES EXCLUDE REGEX ".*_main\\.cc$")
if(NOT Torch_FOUND)
  list(FILTER IOCT_HOST_SOURCES EXCLUDE REGEX ".*/libtorch_segmenter\\.cc$")
endif()
# The readers of bytes from outside (volume files, the B-scan stream) as a small library of their own,
# so that the fuzz targets and their tests link them without the vision, DNN and planning code.
set(IOCT_HOST_IO_SOURCES volume.cc axial_projection.cc bscan_assembler.cc nrrd_io.cc nrrd_gzip.cc
                         zlib_inflate.cc npz_reader.cc heidelberg_vol_reader.cc volume_io.cc
                         microscope_receiver.cc)
list(TRANSFORM IOCT_HOST_IO_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/src/)
list(REMOVE_ITEM IOCT_HOST_SOURCES ${IOCT_HOST_IO_SOURCES})
ioct_library(ioct_host_io
  SOURCES ${IOCT_HOST_IO_SOURCES}
  PUBLIC_DEPS ioct_proto Eigen3::Eigen opencv_core ZLIB::ZLIB)
target_include_directories(ioct_host_io SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
if(IOCT_FUZZ_ONLY)
  return()
endif()

ioct_library(ioct_host
  SOURCES ${IOCT_HOST_SOURCES}
  PUBLIC_DEPS ioct_host_io ioct_proto Eigen3::Eigen ${OpenCV_LIBS} ZLIB::ZLIB nlohmann_json::nlohmann_json)
target_include_directories(ioct_host SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(ioct_host PUBLIC IOCT_HOST_MODELS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
# The libtorch segmenter (issue 4): only when find_package(Torch) succeeded (top-level CMakeLists).
if(Torch_FOUND)
  target_link_libraries(ioct_host PRIVATE ${TORCH_LIBRARIES})
  target_include_directories(ioct_host SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
  target_compile_definitions(ioct_host PUBLIC IOCT_HAVE_LIBTORCH)
  message(STATUS "ioct: libtorch segmenter enabled (Torch ${Torch_VERSION})")
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/ioct_host_main.cc)
  ioct_executable(ioct-host SOURCES src/ioct_host_main.cc DEPS ioct_host ioct_command_line)
endif()

# The host service (issue 13, docs/host_service.md): the navigation session and its device interfaces
# (include/ioct/host/service/), the operator API server, the config and replay of ioct-hostd. One concept
# per host/service/*.cc file, picked up without editing this list; *_main.cc are executables.
file(GLOB IOCT_HOST_SERVICE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/service/*.cc)
list(FILTER IOCT_HOST_SERVICE_SOURCES EXCLUDE REGEX ".*_main\\.cc$")
if(IOCT_HOST_SERVICE_SOURCES)
  ioct_library(ioct_host_service
    SOURCES ${IOCT_HOST_SERVICE_SOURCES}
    PUBLIC_DEPS ioct_host ioct_proto)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/service/hostd_main.cc)
  ioct_executable(ioct-hostd SOURCES service/hostd_main.cc DEPS ioct_host_service)
endif()
# The 3D Slicer bridge's figures (docs/slicer.md): throughput to a local client, the cost to the pose, the
# latency to the TRANSFORM. A short smoke run in CTest (label benchmark).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/service/igtl_benchmark_main.cc)
  ioct_executable(ioct-igtl-benchmark SOURCES service/igtl_benchmark_main.cc DEPS ioct_host_service)
  if(IOCT_BUILD_TESTS)
    add_test(NAME ioct-igtl-benchmark.smoke COMMAND ioct-igtl-benchmark --seconds 0.5 --rate-hz 4 --downsample 2)
    set_tests_properties(ioct-igtl-benchmark.smoke PROPERTIES LABELS "benchmark" TIMEOUT 300)
  endif()
endif()

# Benchmarks beside the code they measure: host/bench/*_benchmark.cc, one executable each.
file(GLOB IOCT_HOST_BENCHMARKS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_benchmark.cc)
foreach(source ${IOCT_HOST_BENCHMARKS})
  get_filename_component(stem ${source} NAME_WE)
  string(REPLACE "_" "-" exe ${stem})
  ioct_benchmark(ioct-${exe} SOURCES ${source} DEPS ioct_host)
endforeach()
