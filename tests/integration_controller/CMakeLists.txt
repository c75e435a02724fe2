# Multi-process test of the motion controller: ioct-controller + ioct-drive-sim on the simulated CAN bus
# (+ ioct-modbus-sim for the E-stop), driven by a host-side MotionClient over TCP loopback.
if(TARGET ioct-controller AND TARGET ioct-drive-sim AND TARGET ioct-modbus-sim AND TARGET ioct_motion_client)
  ioct_doctest(ioct_integration_controller_tests SOURCES controller_integration_test.cc controller_command_line_test.cc
               DEPS ioct_motion_client ioct_proto ioct_child_process LABELS integration)
  add_dependencies(ioct_integration_controller_tests ioct-controller ioct-drive-sim ioct-modbus-sim)
endif()
