# tools/eval_pose/: accuracy and speed of the vision pipeline (issue 5) on simulated volumes rendered by
# tools/sim (ioct_sim), optionally with lost B-scans, and the robot-pose consistency check on the real
# needle volumes. Uses the trained networks (host/models) through MakeSegmenter.
# tools/ folders are added in alphabetical order, so ioct_sim is not defined yet: test for its folder
# (target names are resolved when the build is generated).
if(NOT EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  message(STATUS "ioct: tools/eval_pose skipped (tools/sim absent)")
  return()
endif()
ioct_executable(ioct-eval-pose SOURCES eval_pose_main.cc debug_images.cc tip_error_breakdown.cc
                DEPS ioct_sim ioct_host ioct_command_line)
target_include_directories(ioct-eval-pose PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
