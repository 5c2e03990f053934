include(GoogleTest)

# Test data: the project's own files, and the Debian package assimp-testmodels (deploy/setup.sh).
set(LODSMITH_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
set(LODSMITH_ASSIMP_MODELS /usr/share/assimp/models)

# lodsmith_test(NAME [COST seconds] SOURCES...). COST is the test's rough time under ASan: a CI
# checkout has no CTestCostData.txt, so without it ctest starts tests in definition order and the
# long integration tests (and the CLI script) would start last and run alone at the end.
function(lodsmith_test name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "" "COST" "")
  set(sources ${ARG_UNPARSED_ARGUMENTS})
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE lodsmith_io GTest::gtest_main nlohmann_json::nlohmann_json lodsmith_flags)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    LODSMITH_TEST_DATA="${LODSMITH_TEST_DATA}" LODSMITH_ASSIMP_MODELS="${LODSMITH_ASSIMP_MODELS}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 COST ${ARG_COST})
endfunction()

lodsmith_test(io_test io/bundle_test.cpp io/import_test.cpp io/export_test.cpp io/alloc_budget_test.cpp)

# The CLI as a user runs it: exit codes, messages, and every written GLB through the Khronos validator.
add_test(NAME cli.convert_and_validate
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/client/cli_test.sh $<TARGET_FILE:lodsmith>
          ${CMAKE_CURRENT_SOURCE_DIR}/validator/validate.js ${LODSMITH_ASSIMP_MODELS} ${LODSMITH_TEST_DATA})
# 170 s under ASan in CI, 300-500 s on a slower 2-core VM: the limit is for a hang, not for speed.
# The longest test of the suite: first to start (COST), so it runs beside the others.
set_tests_properties(cli.convert_and_validate PROPERTIES TIMEOUT 900 COST 500)

lodsmith_test(volume_test worker/voxelize_test.cpp worker/distance_test.cpp worker/marching_cubes_test.cpp)

# Benchmarks: built, not run by CTest (timings belong in docs/NOTES.md, not in assertions).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(volume_bench bench/volume_bench.cpp)
  target_link_libraries(volume_bench PRIVATE lodsmith_io benchmark::benchmark lodsmith_flags)
  target_compile_definitions(volume_bench PRIVATE LODSMITH_ASSIMP_MODELS="${LODSMITH_ASSIMP_MODELS}")
  add_executable(sweep_bench bench/sweep_bench.cpp)
  target_link_libraries(sweep_bench PRIVATE lodsmith_io benchmark::benchmark lodsmith_flags)
  target_compile_definitions(sweep_bench PRIVATE LODSMITH_ASSIMP_MODELS="${LODSMITH_ASSIMP_MODELS}")
  add_executable(color_bench bench/color_bench.cpp)
  target_link_libraries(color_bench PRIVATE lodsmith_io lodsmith_flags)
  target_compile_definitions(color_bench PRIVATE LODSMITH_ASSIMP_MODELS="${LODSMITH_ASSIMP_MODELS}" LODSMITH_TEST_DATA="${LODSMITH_TEST_DATA}")
  add_executable(simplify_bench bench/simplify_bench.cpp)
  target_link_libraries(simplify_bench PRIVATE lodsmith_io benchmark::benchmark lodsmith_flags)
  target_compile_definitions(simplify_bench PRIVATE LODSMITH_ASSIMP_MODELS="${LODSMITH_ASSIMP_MODELS}" LODSMITH_TEST_DATA="${LODSMITH_TEST_DATA}")
  # OpenVDB is the voxelizer's peer; Debian ships only a find module, in OpenVDB's own folder.
  list(APPEND CMAKE_MODULE_PATH /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB)
  find_package(OpenVDB QUIET)
  if(OpenVDB_FOUND)
    target_link_libraries(volume_bench PRIVATE OpenVDB::openvdb)
    target_compile_definitions(volume_bench PRIVATE LODSMITH_HAVE_OPENVDB)
  else()
    message(STATUS "OpenVDB not found: volume_bench runs without its peer")
  endif()
endif()

# Process-peak memory of a 512^3 run: its own executable so nothing else counts toward the peak.
lodsmith_test(memory_test COST 30 worker/memory_test.cpp)

lodsmith_test(simplify_test worker/simplify_test.cpp worker/bucket_queue_test.cpp)
lodsmith_test(parallel_test worker/parallel_test.cpp)
lodsmith_test(skin_test worker/skin_transfer_test.cpp)

lodsmith_test(sweep_test worker/sweep_test.cpp)
lodsmith_test(surface_distance_test worker/surface_distance_test.cpp)
lodsmith_test(preview_test worker/preview_test.cpp)
lodsmith_test(color_grid_test worker/color_grid_test.cpp worker/material_transfer_test.cpp)
lodsmith_test(bake_test COST 20 worker/bake_test.cpp)
lodsmith_test(vertex_normals_test worker/vertex_normals_test.cpp worker/triangle_grid_test.cpp worker/triangle_mesh_test.cpp)

# The service as users meet it: lodsmith-server and the CLI as real processes on loopback.
add_library(lodsmith_health_proto)
protobuf_generate(TARGET lodsmith_health_proto LANGUAGE cpp
                  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/integration/health.proto
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/integration
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/integration)
protobuf_generate(TARGET lodsmith_health_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
                  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/integration/health.proto
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/integration
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/integration)
target_include_directories(lodsmith_health_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/integration)
target_link_libraries(lodsmith_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
lodsmith_test(service_test COST 60 integration/service_test.cpp)
target_link_libraries(service_test PRIVATE lodsmith_job lodsmith_grpc lodsmith_health_proto)
target_compile_definitions(service_test PRIVATE
  LODSMITH_SERVER_BIN="$<TARGET_FILE:lodsmith-server>" LODSMITH_CLI_BIN="$<TARGET_FILE:lodsmith>"
  LODSMITH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(service_test lodsmith-server lodsmith)
lodsmith_test(job_test worker/job_test.cpp)
target_link_libraries(job_test PRIVATE lodsmith_job)
lodsmith_test(redis_queue_test server/redis_queue_test.cpp)
target_link_libraries(redis_queue_test PRIVATE lodsmith_server_lib)
lodsmith_test(workers_test COST 60 integration/workers_test.cpp)
target_link_libraries(workers_test PRIVATE lodsmith_job lodsmith_grpc)
target_compile_definitions(workers_test PRIVATE
  LODSMITH_SERVER_BIN="$<TARGET_FILE:lodsmith-server>" LODSMITH_WORKER_BIN="$<TARGET_FILE:lodsmith-worker>")
add_dependencies(workers_test lodsmith-server lodsmith-worker)

# The deployment files (no container engine here): YAML parses, commands and flags exist, the
# compose topology is the workers test's, the ConfigMap's config is accepted by the server.
add_test(NAME deploy.check COMMAND python3 ${PROJECT_SOURCE_DIR}/deploy/check_deploy.py $<TARGET_FILE_DIR:lodsmith-server>)
