# ioct-drive-sim: CiA 402 drives on a (simulated) CAN bus. See docs/can.md.
add_library(ioct_drive_sim_lib STATIC object_dictionary.cc sdo_server.cc stage_model.cc simulated_drive.cc
                                      simulated_drive_runtime.cc fault_injector.cc)
target_include_directories(ioct_drive_sim_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ioct_drive_sim_lib PUBLIC ioct_drivers)
ioct_warnings(ioct_drive_sim_lib)
if(NOT IOCT_FUZZ_ONLY)  # the fuzz build needs the library only (tests/fuzz)
  ioct_executable(ioct-drive-sim SOURCES drive_sim_main.cc drive_sim_options.cc DEPS ioct_drive_sim_lib
                  nlohmann_json::nlohmann_json)
endif()
