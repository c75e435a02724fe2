# tools/sim/: the iOCT microscope simulator (issue 3): library ioct_sim (eye/needle/scanner model,
# renderer, ground truth, B-scan streamer, dataset export) and the ioct-sim command line.
# Depends on host (Volume, NRRD, virtual B-scan) and proto (the B-scan link).
file(GLOB IOCT_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(FILTER IOCT_SIM_SOURCES EXCLUDE REGEX ".*_main\\.cc$")
ioct_library(ioct_sim
  SOURCES ${IOCT_SIM_SOURCES}
  PUBLIC_DEPS ioct_host ioct_proto Threads::Threads nlohmann_json::nlohmann_json)

ioct_executable(ioct-sim SOURCES src/ioct_sim_main.cc DEPS ioct_sim ioct_command_line)

ioct_benchmark(ioct-sim-render-benchmark SOURCES bench/render_benchmark.cc DEPS ioct_sim)
