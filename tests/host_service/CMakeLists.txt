# tests/host_service/: the host service (host/service/, issue 13) on fake devices (fake_devices.h): the
# navigation session, the approval component, the operator link and the plan stages. The pose estimator and
# the layer probe are the real ones, on the synthetic volumes of tests/host.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
ioct_doctest(ioct_host_service_tests SOURCES ${sources} DEPS ioct_host_service LABELS unit)
if(TARGET ioct_host_service_tests)
  target_include_directories(ioct_host_service_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/host)
endif()
