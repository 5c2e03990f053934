add_executable(lodsmith
  main.cpp
)
set_target_properties(lodsmith PROPERTIES OUTPUT_NAME lodsmith)
target_link_libraries(lodsmith PRIVATE lodsmith_io CLI11::CLI11 nlohmann_json::nlohmann_json lodsmith_warnings)
