# drivers/: device protocols on top of hal/: CANopen CiA 301/402 drives, Modbus I/O devices.
file(GLOB IOCT_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
ioct_library(ioct_drivers SOURCES ${IOCT_DRIVERS_SOURCES} PUBLIC_DEPS ioct_hal)
