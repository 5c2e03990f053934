# lodsmith_proto: the contract between server, worker and client (C++ from protoc).
find_package(Protobuf REQUIRED)
add_library(lodsmith_proto)
protobuf_generate(TARGET lodsmith_proto LANGUAGE cpp
                  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/lodsmith/v1/sweep.proto
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(lodsmith_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(lodsmith_proto PUBLIC protobuf::libprotobuf)
