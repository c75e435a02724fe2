# Multi-process CAN tests (label integration): ioct-drive-sim driven by an independent python-can master
# (raw CiA 301/402 frames) and by our drivers/ over the simulated udp_multicast bus.
add_test(NAME IndependentCanopenMaster.ProfilePositionMove
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/profile_position_master_test.py
                 $<TARGET_FILE:ioct-drive-sim>)
set_tests_properties(IndependentCanopenMaster.ProfilePositionMove PROPERTIES LABELS "integration" TIMEOUT 120)
ioct_doctest(ioct_drive_sim_integration_tests
  SOURCES drive_sim_integration_test.cc
  DEPS ioct_drivers ioct_child_process nlohmann_json::nlohmann_json
  LABELS integration)
if(TARGET ioct_drive_sim_integration_tests)
  add_dependencies(ioct_drive_sim_integration_tests ioct-drive-sim)
endif()
add_test(NAME BringupCli.AgainstSimulators COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bringup_cli_test.sh ${PROJECT_BINARY_DIR}/bin
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(BringupCli.AgainstSimulators PROPERTIES LABELS "integration" TIMEOUT 120)
