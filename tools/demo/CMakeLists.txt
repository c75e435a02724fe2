# tools/demo: the closed-loop simulated injection (ioct-demo). The loop (an adapter of the host service's
# NavigationSession, host/service/), the benches (the processes of
# the demo, or the in-process stand-ins of the console) and the shared set-up are one library
# (ioct_demo_loop) that the operator console links too.
if(EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  add_library(ioct_demo_loop STATIC closed_loop.cc simulated_robot.cc in_process_bench.cc process_bench.cc
                                    demo_setup.cc)
  target_include_directories(ioct_demo_loop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ioct_demo_loop PUBLIC ioct_host_service ioct_host ioct_sim ioct_proto ioct_child_process
                                            nlohmann_json::nlohmann_json)
  ioct_warnings(ioct_demo_loop)
  ioct_executable(ioct-demo SOURCES demo_main.cc error_plot.cc DEPS ioct_demo_loop ioct_command_line)
  # The processes ioct-demo starts.
  foreach(program ioct-sim ioct-drive-sim ioct-modbus-sim ioct-controller)
    if(TARGET ${program})
      add_dependencies(ioct-demo ${program})
    endif()
  endforeach()
else()
  message(STATUS "ioct: tools/demo needs tools/sim (ioct_sim); ioct-demo skipped")
endif()
