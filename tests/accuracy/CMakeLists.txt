# tests/accuracy/: a short ioct-eval-pose run (10 simulated volumes at half the A-scans, with and
# without lost B-scans) with generous bounds on the median tip and angle errors, so that CI catches a
# pipeline or model change that breaks the pose accuracy (docs/vision.md). Label accuracy; ~7 s here.
if(IOCT_BUILD_TESTS AND TARGET ioct-eval-pose)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME accuracy.eval_pose_smoke
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_eval_pose.py
                   $<TARGET_FILE:ioct-eval-pose> ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(accuracy.eval_pose_smoke PROPERTIES LABELS "accuracy" TIMEOUT 300)
endif()
