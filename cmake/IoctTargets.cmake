# Helpers every part uses, so warnings, output folders and test registration are stated once.

# Our own code builds with these warnings, as errors unless IOCT_WERROR is OFF (STYLE.md, Tooling).
function(ioct_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic $<$<BOOL:${IOCT_WERROR}>:-Werror>)
endfunction()

# ioct_library(NAME SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# A static library whose public headers live in <part>/include (rooted at ioct/).
function(ioct_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    message(STATUS "ioct: ${name} has no sources yet; skipped")
    return()
  endif()
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  ioct_warnings(${name})
endfunction()

# ioct_executable(NAME SOURCES ... [DEPS ...]) -> <build>/bin/NAME
function(ioct_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  ioct_warnings(${name})
endfunction()

# ioct_doctest(NAME SOURCES ... [DEPS ...] [LABELS ...])
# One doctest executable; each TEST_CASE becomes its own CTest test with the given labels. A test case
# that lacks its data or device calls ioct::test::Skip (tests/test_skip.h) and the program exits 77,
# which CTest reports as Skipped; the reason is the "SKIPPED: ..." line of its output.
function(ioct_doctest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT IOCT_BUILD_TESTS)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES} ${PROJECT_SOURCE_DIR}/tests/doctest_main.cc)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} doctest::doctest)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE IOCT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             IOCT_BINARY_DIR="${PROJECT_BINARY_DIR}"
                                             IOCT_DATA_DIR="${IOCT_DATA_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  ioct_warnings(${name})
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  doctest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT 300 SKIP_RETURN_CODE 77)
  # The program's own name becomes a label of each of its tests too, so a stage can run the tests of
  # the programs it built: ctest -L '^ioct_proto_tests$' (tools/run_sanitizer_tests.sh). doctest's
  # PROPERTIES take one value per property, so CTest sets both labels after the discovered tests load.
  set(label_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
  file(WRITE ${label_file} "foreach(test IN LISTS ${name}_TESTS)\n"
                           "  set_tests_properties(\"\${test}\" PROPERTIES LABELS \"${ARG_LABELS};${name}\")\n"
                           "endforeach()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${label_file})
endfunction()

# ioct_benchmark(NAME SOURCES ... [DEPS ...])
# A Google Benchmark executable in <build>/bin, run once as a smoke test in CTest (label benchmark).
function(ioct_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  if(NOT IOCT_BUILD_BENCHMARKS)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE IOCT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             IOCT_DATA_DIR="${IOCT_DATA_DIR}")
  ioct_warnings(${name})
  if(IOCT_BUILD_TESTS)
    add_test(NAME ${name}.smoke COMMAND ${name} --benchmark_min_time=0.001 --benchmark_repetitions=1)
    set_tests_properties(${name}.smoke PROPERTIES LABELS "benchmark" TIMEOUT 300)
  endif()
endfunction()
