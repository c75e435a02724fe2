file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
ioct_doctest(ioct_sim_tests SOURCES ${sources} DEPS ioct_sim)
