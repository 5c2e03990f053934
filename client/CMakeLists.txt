add_executable(lodsmith
  main.cpp
  sweep_command.cpp
  remote.cpp
)
set_target_properties(lodsmith PROPERTIES OUTPUT_NAME lodsmith)
target_include_directories(lodsmith PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(lodsmith PRIVATE lodsmith_io lodsmith_job lodsmith_grpc lodsmith_proto OpenSSL::Crypto CLI11::CLI11 nlohmann_json::nlohmann_json lodsmith_flags)
