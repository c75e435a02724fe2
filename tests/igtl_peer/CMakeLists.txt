# tests/igtl_peer/: ioct-hostd's 3D Slicer bridge (issue 15, docs/slicer.md) against independent peers over
# real sockets (and ioct-demo --igtl's navigations against the Python client): OpenIGTLink's own
# ReceiveClient example, built here from the sources Debian's
# openigtlink-examples installs (not copied into this repository), linked to libopenigtlink-dev's library
# directly (not through UseOpenIGTLink.cmake); and a Python client written from the protocol description
# (run_igtl_peers.py, /usr/bin/python3 with numpy). Both packages are in tools/debian-packages.txt; without
# them the tests are not registered and configure says so.
set(IOCT_IGTL_EXAMPLES_DIR "/usr/share/doc/openigtlink-examples/examples" CACHE PATH
    "The OpenIGTLink example sources (Debian: openigtlink-examples)")
find_package(OpenIGTLink QUIET NO_MODULE)
if(OpenIGTLink_FOUND)
  find_library(IOCT_OPENIGTLINK_LIBRARY NAMES ${OpenIGTLink_LIBRARIES} HINTS ${OpenIGTLink_LIBRARY_DIRS})
endif()
set(receive_client ${IOCT_IGTL_EXAMPLES_DIR}/Receiver/ReceiveClient.cxx)
if(NOT IOCT_BUILD_TESTS OR NOT TARGET ioct-hostd)
  return()
endif()
# The demo's navigations as 3D Slicer sees them (ioct-demo --igtl; one navigation in air, the separate
# processes), against the Python client alone: it needs neither libOpenIGTLink nor its examples.
if(TARGET ioct-demo)
  add_test(NAME igtl_peer.demo
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/run_demo_igtl.py $<TARGET_FILE:ioct-demo>
                   ${CMAKE_CURRENT_BINARY_DIR}/demo_work)
  set_tests_properties(igtl_peer.demo PROPERTIES LABELS "integration" TIMEOUT 900)
endif()
if(NOT OpenIGTLink_FOUND OR NOT IOCT_OPENIGTLINK_LIBRARY OR NOT EXISTS ${receive_client})
  set(missing "")
  if(NOT OpenIGTLink_FOUND OR NOT IOCT_OPENIGTLINK_LIBRARY)
    string(APPEND missing " libopenigtlink-dev (OpenIGTLinkConfig.cmake and its library)")
  endif()
  if(NOT EXISTS ${receive_client})
    string(APPEND missing " openigtlink-examples (${receive_client})")
  endif()
  message(STATUS "ioct: OpenIGTLink peer tests NOT built: missing${missing}; tools/setup.sh installs them. "
                 "ioct-hostd's bridge itself needs neither.")
  return()
endif()
message(STATUS "ioct: OpenIGTLink ${OpenIGTLink_VERSION_MAJOR}.${OpenIGTLink_VERSION_MINOR} peer tests "
               "(${IOCT_OPENIGTLINK_LIBRARY}, ${receive_client})")
# The example as its authors wrote it: not our code, so not under our warnings.
add_executable(igtl-receive-client ${receive_client})
target_include_directories(igtl-receive-client SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
target_link_libraries(igtl-receive-client PRIVATE ${IOCT_OPENIGTLINK_LIBRARY} Threads::Threads)
target_compile_options(igtl-receive-client PRIVATE -w)
set_target_properties(igtl-receive-client PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

if(TARGET ioct-sim)
  if(TARGET protobuf::protoc)
    set(ioct_protoc $<TARGET_FILE:protobuf::protoc>)
  else()
    find_program(ioct_protoc protoc REQUIRED)
  endif()
  add_test(NAME igtl_peer.replay
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/run_igtl_peers.py
                   $<TARGET_FILE:ioct-hostd> $<TARGET_FILE:ioct-sim> $<TARGET_FILE:igtl-receive-client>
                   ${ioct_protoc} ${PROJECT_SOURCE_DIR}/proto ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(igtl_peer.replay PROPERTIES LABELS "integration" TIMEOUT 300)
endif()

# Our encodings against the library's, in both directions (label unit).
ioct_doctest(ioct_igtl_library_crosscheck_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/igtl_library_crosscheck_test.cc
             DEPS ioct_host_service ${IOCT_OPENIGTLINK_LIBRARY})
if(TARGET ioct_igtl_library_crosscheck_tests)
  target_include_directories(ioct_igtl_library_crosscheck_tests SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
endif()
