# tests/integration_demo/: a short run of ioct-demo (two trials per experiment) and a check of its JSON
# contract (scene, error_um, error_after_correction_um, timing_ms) and of the errors. Label integration.
if(IOCT_BUILD_TESTS AND TARGET ioct-demo)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME integration_demo.short_run
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/run_short_demo.py
                   $<TARGET_FILE:ioct-demo> ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(integration_demo.short_run PROPERTIES LABELS "integration" TIMEOUT 900)
  # A protective stop injected during a navigation (safety I/O frozen): reset, retried, counted (issue 14).
  add_test(NAME integration_demo.fault_retry
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/run_demo_fault_retry.py
                   $<TARGET_FILE:ioct-demo> ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(integration_demo.fault_retry PROPERTIES LABELS "integration" TIMEOUT 900)
  # The same loop beside background load (stress-ng): every trial must complete (issue 14).
  add_test(NAME integration_demo.under_load
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/run_demo_under_load.py
                   $<TARGET_FILE:ioct-demo> ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(integration_demo.under_load PROPERTIES LABELS "integration" TIMEOUT 900
                       SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()
