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

# The doctest main's skip tally (test_skip.h): a program whose test cases all skipped exits 77, one in
# which a case ran exits 0, a failure after a skip exits 1. Plain CTest tests that check the exit status.
if(IOCT_BUILD_TESTS)
  add_executable(ioct_test_skip_selftest test_skip_selftest.cc doctest_main.cc)
  target_link_libraries(ioct_test_skip_selftest PRIVATE doctest::doctest)
  target_include_directories(ioct_test_skip_selftest PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(ioct_test_skip_selftest PRIVATE IOCT_DATA_DIR="${IOCT_DATA_DIR}")
  set_target_properties(ioct_test_skip_selftest PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  ioct_warnings(ioct_test_skip_selftest)
  foreach(check "skips:77" "skips,asserts:0" "fails after a skip:1")
    string(REPLACE ":" ";" parts "${check}")
    list(GET parts 0 cases)
    list(GET parts 1 status)
    add_test(NAME "TestSkip.${cases} exits ${status}"
             COMMAND sh -c "\"$0\" --test-case=\"$1\" >/dev/null; test $? -eq $2"
                     $<TARGET_FILE:ioct_test_skip_selftest> ${cases} ${status})
    set_tests_properties("TestSkip.${cases} exits ${status}" PROPERTIES LABELS unit TIMEOUT 60)
  endforeach()
endif()
