# proto/: the schemas (the only contract between processes) and the link library that carries them.
set(IOCT_PROTO_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/ioct/v1/common.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/ioct/v1/bscan.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/ioct/v1/motion.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/ioct/v1/operator.proto)

add_library(ioct_proto_messages STATIC ${IOCT_PROTO_FILES})
protobuf_generate(TARGET ioct_proto_messages LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_include_directories(ioct_proto_messages PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(ioct_proto_messages PUBLIC protobuf::libprotobuf)

file(GLOB IOCT_PROTO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
ioct_library(ioct_proto SOURCES ${IOCT_PROTO_SOURCES} PUBLIC_DEPS ioct_proto_messages Threads::Threads)
