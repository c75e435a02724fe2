# ioct-modbus-sim: the pedal / E-stop I/O module as a libmodbus TCP server. See docs/modbus_register_map.md.
ioct_executable(ioct-modbus-sim SOURCES modbus_sim_main.cc DEPS ioct_drivers)
