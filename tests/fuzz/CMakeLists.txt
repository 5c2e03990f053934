# libFuzzer harnesses (clang only; configure with -DLODSMITH_FUZZ=ON, see tests/fuzz/run.sh).
set(LODSMITH_FUZZ_FORMATS gltf glb obj ply stl draco image)
foreach(format ${LODSMITH_FUZZ_FORMATS})
  add_executable(fuzz_${format} fuzz_import.cpp)
  target_compile_definitions(fuzz_${format} PRIVATE LODSMITH_FUZZ_FORMAT="${format}")
  target_link_libraries(fuzz_${format} PRIVATE lodsmith_io lodsmith_flags)
  target_compile_options(fuzz_${format} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${format} PRIVATE -fsanitize=fuzzer)
  # Every input that ever crashed a harness is replayed once by CTest.
  set(regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${format})
  if(EXISTS ${regressions})
    add_test(NAME fuzz.${format}.regressions COMMAND fuzz_${format} -runs=1 ${regressions})
  endif()
endforeach()

# The server's request validation: upload framing, bundles, specs.
add_executable(fuzz_request fuzz_request.cpp)
target_link_libraries(fuzz_request PRIVATE lodsmith_server_lib lodsmith_flags)
target_compile_options(fuzz_request PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_request PRIVATE -fsanitize=fuzzer)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/request)
  add_test(NAME fuzz.request.regressions COMMAND fuzz_request -runs=1 ${CMAKE_CURRENT_SOURCE_DIR}/regressions/request)
endif()

# The pipeline's algorithms (every LOD method, score, bake) on generated triangle soups.
add_executable(fuzz_pipeline fuzz_pipeline.cpp)
target_link_libraries(fuzz_pipeline PRIVATE lodsmith_core lodsmith_flags)
target_compile_options(fuzz_pipeline PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_pipeline PRIVATE -fsanitize=fuzzer)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/pipeline)
  add_test(NAME fuzz.pipeline.regressions COMMAND fuzz_pipeline -runs=1 ${CMAKE_CURRENT_SOURCE_DIR}/regressions/pipeline)
endif()
