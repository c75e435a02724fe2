# tests/integration_hostd/: ioct-hostd as its own process with a replay of simulator volumes, driven by an
# operator client written in Python from proto/ioct/v1/operator.proto (protoc --python_out at test time,
# Debian's python3-protobuf, /usr/bin/python3). Skips (exit 77, with the reason) only where that package
# is missing. Label integration.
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
