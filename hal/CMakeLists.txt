# hal/: interfaces to the outside world (CAN bus, clock, Modbus port), real and simulated
# implementations, and mocks. Depends on proto/ (for check.h) and system libraries only.
file(GLOB IOCT_HAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
ioct_library(ioct_hal SOURCES ${IOCT_HAL_SOURCES} PUBLIC_DEPS ioct_proto PkgConfig::MODBUS Threads::Threads)
if(TARGET ioct_hal)
  target_compile_definitions(ioct_hal PRIVATE MSGPACK_NO_BOOST)
endif()
