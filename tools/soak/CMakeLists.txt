# tools/soak/: ioct-soak, a bounded soak of the controller with injected faults against the real
# processes on loopback (issue 14). The short version runs in CTest; the long one by hand (docs/safety.md).
if(TARGET ioct_motion_client AND TARGET ioct_child_process)
  ioct_executable(ioct-soak SOURCES soak_main.cc DEPS ioct_motion_client ioct_child_process ioct_proto ioct_command_line)
  if(IOCT_BUILD_TESTS AND TARGET ioct-controller AND TARGET ioct-drive-sim AND TARGET ioct-modbus-sim)
    add_dependencies(ioct-soak ioct-controller ioct-drive-sim ioct-modbus-sim)
    add_test(NAME integration_soak.short
             COMMAND ioct-soak --bin ${CMAKE_BINARY_DIR}/bin --work ${CMAKE_CURRENT_BINARY_DIR}/soak_short
                     --duration-s 60 --seed 1 --json ${CMAKE_CURRENT_BINARY_DIR}/soak_short.json)
    set_tests_properties(integration_soak.short PROPERTIES LABELS "integration" TIMEOUT 300)
  endif()
endif()
