# Bring-up CLIs for the first power-on of the real robot (docs/bringup.md).
add_library(ioct_bringup_decoder STATIC frame_decoder.cc)
target_include_directories(ioct_bringup_decoder PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ioct_bringup_decoder PUBLIC ioct_drivers)
ioct_warnings(ioct_bringup_decoder)
ioct_executable(ioct-can-monitor SOURCES can_monitor_main.cc DEPS ioct_bringup_decoder)
ioct_executable(ioct-sdo SOURCES sdo_main.cc DEPS ioct_drivers)
ioct_executable(ioct-jog SOURCES jog_main.cc DEPS ioct_drivers)
ioct_executable(ioct-modbus-probe SOURCES modbus_probe_main.cc DEPS ioct_drivers)
