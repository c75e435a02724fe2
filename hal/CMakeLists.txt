# hal/: interfaces to the outside world (CAN bus, clock, Modbus port), real and simulated
# implementations, and mocks. Depends on proto/ (for check.h) and system libraries only.
# ioct_command_line (command-line values, standard library only) is its own library, so that host
# mains can parse flags the same way without linking the rest of hal.
ioct_library(ioct_command_line SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/command_line.cc)
file(GLOB IOCT_HAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(REMOVE_ITEM IOCT_HAL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/command_line.cc)
ioct_library(ioct_hal SOURCES ${IOCT_HAL_SOURCES}
             PUBLIC_DEPS ioct_proto ioct_command_line PkgConfig::MODBUS Threads::Threads)
if(TARGET ioct_hal)
  target_compile_definitions(ioct_hal PRIVATE MSGPACK_NO_BOOST)
endif()
