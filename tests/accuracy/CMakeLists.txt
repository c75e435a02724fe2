# tests/accuracy/: a short ioct-eval-pose run (10 simulated volumes at half the A-scans, with and
# without lost B-scans) with generous bounds on the median tip and angle errors, so that CI catches a
# pipeline or model change that breaks the pose accuracy (docs/vision.md), and the tips' consistency with
# the robot on 60 real validation volumes. Label accuracy; ~7 s and ~3 s here.
if(IOCT_BUILD_TESTS AND TARGET ioct-eval-pose)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME accuracy.eval_pose_smoke
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_eval_pose.py
                   $<TARGET_FILE:ioct-eval-pose> ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(accuracy.eval_pose_smoke PROPERTIES LABELS "accuracy" TIMEOUT 300)
  # The real needle volumes' robot consistency (issue 11); skipped with a reason when IOCT_DATA_DIR (../shared/data) is absent.
  add_test(NAME accuracy.real_robot_consistency
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_real_consistency.py
                   $<TARGET_FILE:ioct-eval-pose> ${IOCT_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(accuracy.real_robot_consistency PROPERTIES LABELS "accuracy" TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
# The layer surfaces on the shared Heidelberg B-scans and simulated B-scans (issue 12); ~15 s here.
if(IOCT_BUILD_TESTS AND TARGET ioct-eval-layers)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME accuracy.eval_layers
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_eval_layers.py
                   $<TARGET_FILE:ioct-eval-layers> ${IOCT_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(accuracy.eval_layers PROPERTIES LABELS "accuracy" TIMEOUT 300)
endif()
