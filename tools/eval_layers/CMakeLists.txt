# tools/eval_layers/: accuracy of the retinal layer surfaces (host/layer_surfaces.h, issue 12) on real
# Heidelberg .vol B-scans (against the device's own ILM and BM lines) and on simulated B-scans (against the
# renderer's truth, with the columns under the needle's shadow counted apart). Writes overlay PNGs.
if(NOT EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  message(STATUS "ioct: tools/eval_layers skipped (tools/sim absent)")
  return()
endif()
ioct_executable(ioct-eval-layers SOURCES eval_layers_main.cc DEPS ioct_sim ioct_host ioct_command_line)
