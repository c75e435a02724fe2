# tools/demo: the closed-loop simulated injection (ioct-demo). The loop, the stand-in robot and the
# shared set-up are one library (ioct_demo_loop) that the operator console links too.
if(EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  add_library(ioct_demo_loop STATIC closed_loop.cc simulated_robot.cc demo_setup.cc)
  target_include_directories(ioct_demo_loop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ioct_demo_loop PUBLIC ioct_host ioct_sim ioct_proto nlohmann_json::nlohmann_json)
  ioct_warnings(ioct_demo_loop)
  ioct_executable(ioct-demo SOURCES demo_main.cc error_plot.cc DEPS ioct_demo_loop)
else()
  message(STATUS "ioct: tools/demo needs tools/sim (ioct_sim); ioct-demo skipped")
endif()
