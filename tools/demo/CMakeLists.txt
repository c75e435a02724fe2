# tools/demo/: ioct-demo, the closed-loop simulated injection (issue 7). Uses host (the planning
# service's pipeline and workflow), tools/sim (the microscope simulator) and proto (approval tokens).
if(EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  ioct_executable(ioct-demo
    SOURCES demo_main.cc closed_loop.cc simulated_robot.cc error_plot.cc
    DEPS ioct_host ioct_sim ioct_proto nlohmann_json::nlohmann_json)
else()
  message(STATUS "ioct: tools/demo needs tools/sim (ioct_sim); ioct-demo skipped")
endif()
