file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
# The readers of outside bytes (ioct_host_io, host/CMakeLists.txt) are tested against that library alone.
set(io_sources volume_test.cc volume_io_test.cc nrrd_io_test.cc npz_reader_test.cc
               heidelberg_vol_reader_test.cc bscan_assembler_test.cc microscope_receiver_test.cc)
list(TRANSFORM io_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
list(REMOVE_ITEM sources ${io_sources})
# tests/allocation_guard.cc replaces operator new in these programs (the readers' cap on single
# allocations, the pose estimator's allocation count).
ioct_doctest(ioct_host_io_tests SOURCES ${io_sources} ${PROJECT_SOURCE_DIR}/tests/allocation_guard.cc
             DEPS ioct_host_io)
ioct_doctest(ioct_host_tests SOURCES ${sources} ${PROJECT_SOURCE_DIR}/tests/allocation_guard.cc DEPS ioct_host)
