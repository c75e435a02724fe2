# tools/console/: ioct-console, the operator console (issue 7), OpenCV highgui. Runs on the simulated
# microscope and robot of tools/demo; libmodbus for the foot pedal.
if(EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)  # ioct_demo_loop comes from tools/demo
  ioct_executable(ioct-console
    SOURCES console_main.cc console_view.cc
    DEPS ioct_demo_loop ioct_hal PkgConfig::MODBUS)
endif()
