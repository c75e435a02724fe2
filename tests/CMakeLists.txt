# tests/: doctest unit tests (HAL mocked), one folder per part, and multi-process integration tests.
# Labels: unit, integration, gpu, hw, benchmark (benchmark smoke runs are registered beside the code).
file(GLOB IOCT_TEST_DIRS CONFIGURE_DEPENDS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${IOCT_TEST_DIRS})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt AND NOT dir MATCHES "/fuzz$")
    add_subdirectory(${dir})
  endif()
endforeach()
if(IOCT_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
