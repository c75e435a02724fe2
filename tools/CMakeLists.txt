# tools/: simulators, bring-up CLIs, the operator console, the demo, training scripts. May use any part.
# Each tool lives in its own subfolder with its own CMakeLists.txt.
file(GLOB IOCT_TOOL_DIRS CONFIGURE_DEPENDS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${IOCT_TOOL_DIRS})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
