# ioct-motion-client: a host-side client of ioct-controller (Hello, signed Plan, Heartbeats, states).
# The MotionClient library is also used by tests/integration_controller.
add_library(ioct_motion_client STATIC motion_client.cc)
target_include_directories(ioct_motion_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ioct_motion_client PUBLIC ioct_proto nlohmann_json::nlohmann_json)
ioct_warnings(ioct_motion_client)
ioct_executable(ioct-motion-client SOURCES motion_client_main.cc DEPS ioct_motion_client ioct_command_line)
