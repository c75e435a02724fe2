# tests/integration_hostd/: ioct-hostd as its own process with a replay of simulator volumes, driven by an
# operator client written in Python from proto/ioct/v1/operator.proto (operator_client.py; protoc
# --python_out at test time, Debian's python3-protobuf, /usr/bin/python3). Skips (exit 77, with the reason)
# only where that package is missing. Label integration.
if(IOCT_BUILD_TESTS AND TARGET ioct-hostd AND TARGET ioct-sim)
  if(TARGET protobuf::protoc)
    set(ioct_protoc $<TARGET_FILE:protobuf::protoc>)
  else()
    find_program(ioct_protoc protoc REQUIRED)
  endif()
  add_test(NAME integration_hostd.replay
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/run_hostd_replay.py
                   $<TARGET_FILE:ioct-hostd> $<TARGET_FILE:ioct-sim> ${ioct_protoc} ${PROJECT_SOURCE_DIR}/proto
                   ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(integration_hostd.replay PROPERTIES LABELS "integration" TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
# ioct-hostd in live mode with the controller, the drive and Modbus simulators and the microscope
# simulator, each its own process (run_hostd_navigation.py): a navigation started, targeted and approved
# over the operator API reaches the target; an abort during motion stops the robot.
if(IOCT_BUILD_TESTS AND TARGET ioct-hostd AND TARGET ioct-sim AND TARGET ioct-controller AND TARGET ioct-drive-sim
   AND TARGET ioct-modbus-sim)
  add_test(NAME integration_hostd.navigation
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/run_hostd_navigation.py
                   $<TARGET_FILE_DIR:ioct-hostd> ${ioct_protoc} ${PROJECT_SOURCE_DIR}/proto
                   ${CMAKE_CURRENT_BINARY_DIR}/work_navigation)
  set_tests_properties(integration_hostd.navigation PROPERTIES LABELS "integration" TIMEOUT 900
                       SKIP_RETURN_CODE 77)
endif()
