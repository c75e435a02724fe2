# tests/host_service_io/: unit tests of ioct-hostd's own parts in host/service/ (issue 13): the config,
# the recorded-volume replay, the operator images and the operator server over real sockets. The
# navigation session's tests live in tests/host_service/.
if(TARGET ioct_host_service)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
  ioct_doctest(ioct_host_service_io_tests SOURCES ${sources} DEPS ioct_host_service)
endif()
