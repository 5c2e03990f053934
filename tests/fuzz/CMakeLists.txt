# libFuzzer harnesses (clang only; configure with -DLODSMITH_FUZZ=ON, see tests/fuzz/run.sh).

# fuzz_<name> from `source` linked with `library`; every input that ever crashed it, ran out of
# memory or timed out (regressions/<name>/) is replayed once by CTest, under the fuzz run's
# memory limits and a generous time limit.
function(lodsmith_fuzzer name source library)
  add_executable(fuzz_${name} ${source})
  target_link_libraries(fuzz_${name} PRIVATE ${library} lodsmith_flags)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set(regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  if(EXISTS ${regressions})
    add_test(NAME fuzz.${name}.regressions COMMAND fuzz_${name} -runs=1 -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=30 ${regressions})
  endif()
endfunction()

# Every import decoder, one binary per format.
foreach(format gltf glb obj ply stl draco image)
  lodsmith_fuzzer(${format} fuzz_import.cpp lodsmith_io)
  target_compile_definitions(fuzz_${format} PRIVATE LODSMITH_FUZZ_FORMAT="${format}")
endforeach()

# The server's request validation: upload framing, bundles, specs.
lodsmith_fuzzer(request fuzz_request.cpp lodsmith_server_lib)

# The pipeline's algorithms (every LOD method, score, bake) on generated triangle soups.
lodsmith_fuzzer(pipeline fuzz_pipeline.cpp lodsmith_core)
