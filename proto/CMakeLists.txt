# lodsmith_proto: the messages (sweep spec, tasks, candidates); lodsmith_grpc: the service stubs.
# Together the only contract between server, worker and client.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
add_library(lodsmith_proto)
protobuf_generate(TARGET lodsmith_proto LANGUAGE cpp
                  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/lodsmith/v1/sweep.proto
                         ${CMAKE_CURRENT_SOURCE_DIR}/lodsmith/v1/service.proto
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(lodsmith_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(lodsmith_proto PUBLIC protobuf::libprotobuf)

add_library(lodsmith_grpc)
protobuf_generate(TARGET lodsmith_grpc LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
                  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/lodsmith/v1/service.proto
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(lodsmith_grpc PUBLIC lodsmith_proto gRPC::grpc++)
