# drivers/ tests. Unit tests run the drivers against mocks and against tools/drive_sim's simulated
# drive in-process (deterministic, no sockets). The Modbus integration test talks to ioct-modbus-sim
# and to an independent pymodbus server, each in its own process.
ioct_doctest(ioct_drivers_tests
  SOURCES sdo_client_test.cc cia402_test.cc cia402_drive_test.cc canopen_network_test.cc pdo_mapping_test.cc
          simulated_drive_test.cc
          cia402_sdo_test.cc canopen_services_test.cc joint_scaling_test.cc io_module_test.cc
          ${PROJECT_SOURCE_DIR}/tests/allocation_guard.cc
  DEPS ioct_drivers ioct_drive_sim_lib
  LABELS unit)
ioct_doctest(ioct_drivers_integration_tests
  SOURCES io_module_integration_test.cc
  DEPS ioct_drivers ioct_child_process
  LABELS integration)
if(TARGET ioct_drivers_integration_tests)
  target_compile_definitions(ioct_drivers_integration_tests PRIVATE IOCT_PYTHON="/usr/bin/python3")
  add_dependencies(ioct_drivers_integration_tests ioct-modbus-sim)
endif()
