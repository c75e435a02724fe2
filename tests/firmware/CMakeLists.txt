# Unit tests of the motion controller (drives and I/O mocked). The allocation guard
# (tests/allocation_guard.cc) replaces the global operator new/delete, so it is an executable of its own.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
list(FILTER sources EXCLUDE REGEX ".*tick_allocation_test\\.cc$")
ioct_doctest(ioct_firmware_tests SOURCES ${sources} DEPS ioct_firmware)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tick_allocation_test.cc)
  ioct_doctest(ioct_firmware_allocation_tests
               SOURCES tick_allocation_test.cc ${PROJECT_SOURCE_DIR}/tests/allocation_guard.cc DEPS ioct_firmware)
endif()
