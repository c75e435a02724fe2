# hal/ unit tests. The SocketCAN test is its own program: it exits 77 (CTest: skipped) with the reason
# printed when this kernel has no PF_CAN or no vcan0, and never passes silently.
ioct_doctest(ioct_hal_tests
  SOURCES status_test.cc can_frame_test.cc can_endpoint_test.cc command_line_test.cc udp_can_codec_test.cc
          udp_multicast_can_bus_test.cc python_can_interop_test.cc clock_test.cc libmodbus_port_test.cc
          mock_can_bus_test.cc mock_modbus_port_test.cc
  DEPS ioct_hal
  LABELS unit)
if(TARGET ioct_hal_tests)
  target_compile_definitions(ioct_hal_tests PRIVATE MSGPACK_NO_BOOST IOCT_PYTHON="/usr/bin/python3")
  add_executable(ioct_socketcan_bus_test socketcan_bus_test.cc)
  target_link_libraries(ioct_socketcan_bus_test PRIVATE ioct_hal doctest::doctest)
  ioct_warnings(ioct_socketcan_bus_test)
  set_target_properties(ioct_socketcan_bus_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  add_test(NAME SocketCanBus.vcan0 COMMAND ioct_socketcan_bus_test)
  set_tests_properties(SocketCanBus.vcan0 PROPERTIES LABELS "hw" SKIP_RETURN_CODE 77 TIMEOUT 60)
endif()
