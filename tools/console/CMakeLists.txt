# tools/console/: ioct-console, the operator console (issue 7), OpenCV highgui. Runs on the simulated
# microscope and robot of tools/demo; libmodbus for the foot pedal.
if(EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  ioct_executable(ioct-console
    SOURCES console_main.cc console_view.cc ../demo/closed_loop.cc ../demo/simulated_robot.cc
    DEPS ioct_host ioct_sim ioct_proto PkgConfig::MODBUS nlohmann_json::nlohmann_json)
endif()
