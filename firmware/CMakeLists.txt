# firmware/: the deterministic motion controller (library + ioct-controller process).
# Depends on proto/, hal/, drivers/; never on host/.
file(GLOB IOCT_FIRMWARE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(FILTER IOCT_FIRMWARE_SOURCES EXCLUDE REGEX ".*_main\\.cc$")
ioct_library(ioct_firmware SOURCES ${IOCT_FIRMWARE_SOURCES}
             PUBLIC_DEPS ioct_proto ioct_drivers Eigen3::Eigen Threads::Threads
             PRIVATE_DEPS nlohmann_json::nlohmann_json)
if(NOT IOCT_FUZZ_ONLY AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/ioct_controller_main.cc)
  ioct_executable(ioct-controller SOURCES src/ioct_controller_main.cc DEPS ioct_firmware)
endif()
file(GLOB IOCT_FIRMWARE_BENCHMARKS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_benchmark.cc)
foreach(source ${IOCT_FIRMWARE_BENCHMARKS})
  get_filename_component(stem ${source} NAME_WE)
  string(REPLACE "_" "-" exe ${stem})
  ioct_benchmark(ioct-${exe} SOURCES ${source} DEPS ioct_firmware)
endforeach()
