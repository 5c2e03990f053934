# lodsmith_core: the pipeline's plain-data model and algorithms (no third-party I/O headers).
add_library(lodsmith_core
  core/status.cpp
  core/scene.cpp
  core/triangle_mesh.cpp
  core/triangle_grid.cpp
  core/vertex_normals.cpp
  volume/grid.cpp
  volume/voxelize.cpp
  volume/distance.cpp
  volume/morphology.cpp
  volume/marching_cubes.cpp
  volume/score.cpp
  volume/remesh.cpp
  simplify/simplify.cpp
  simplify/meshopt_method.cpp
  pipeline/lod_methods.cpp
  pipeline/sweep.cpp
  metric/surface_distance.cpp
  render/preview.cpp
  texture/color_grid.cpp
  texture/bake.cpp
  texture/surface_source.cpp
  texture/material_transfer.cpp
  skin/skin_transfer.cpp
  skin/pose.cpp
)
target_include_directories(lodsmith_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lodsmith_core PUBLIC Threads::Threads PRIVATE meshoptimizer::meshoptimizer lodsmith_flags)
# The simplifier at -O3 in optimized builds: 6-7% fewer instructions than -O2 on the 1.1 M-triangle
# benchmark (cachegrind), the same output bytes (no fast-math and no FMA at either level, so the
# IEEE results do not change; docs/NOTES.md, Decisions, session 12).
set_source_files_properties(simplify/simplify.cpp PROPERTIES COMPILE_OPTIONS "$<$<CONFIG:RelWithDebInfo,Release>:-O3>")

# lodsmith_io (with its module lodsmith_oiio): the only targets that include tinygltf, Draco,
# OpenImageIO and tinyobjloader.
# lodsmith_bundle: AssetBundle alone (the folder-confined reader), shared with lodsmith-assimp.
add_library(lodsmith_bundle io/bundle.cpp)
target_link_libraries(lodsmith_bundle PUBLIC lodsmith_core PRIVATE lodsmith_flags)

add_library(lodsmith_io
  io/alloc_budget.cpp
  io/side_files.cpp
  io/image_io.cpp
  io/import.cpp
  io/gltf_import.cpp
  io/gltf_schema.cpp
  io/obj_import.cpp
  io/material_ranges.cpp
  io/mesh_formats.cpp
  io/export.cpp
  io/assimp_import.cpp
)
target_link_libraries(lodsmith_io
  PUBLIC lodsmith_core lodsmith_bundle
  PRIVATE draco::draco tinyobjloader::tinyobjloader_double nlohmann_json::nlohmann_json meshoptimizer::meshoptimizer ${CMAKE_DL_LIBS}
          lodsmith_flags)
# OpenImageIO lives in a module that image_io.cpp loads on the first image (oiio_codec.h): linked
# into the binaries, its ~260 libraries cost every process 0.3-0.4 s of start-up. It is built into
# bin/ beside the executables, where image_io.cpp looks for it (or in ../lib/lodsmith/ from them).
add_library(lodsmith_oiio MODULE io/oiio_codec.cpp)
set_target_properties(lodsmith_oiio PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(lodsmith_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lodsmith_oiio PRIVATE PkgConfig::OIIO lodsmith_flags)
target_compile_definitions(lodsmith_io PRIVATE LODSMITH_OIIO_MODULE="$<TARGET_FILE_NAME:lodsmith_oiio>")
add_dependencies(lodsmith_io lodsmith_oiio)
# tinygltf's own sources are not ours to warn about.
set_source_files_properties(io/gltf_import.cpp PROPERTIES COMPILE_OPTIONS "-Wno-shadow;-Wno-unused-parameter")

# lodsmith-assimp: the converter process for FBX, COLLADA, 3DS and assimp's other formats
# (assimp_import.h). Assimp is linked here only, never into a process that serves or schedules.
add_executable(lodsmith-assimp io/assimp_helper.cpp)
target_link_libraries(lodsmith-assimp PRIVATE lodsmith_bundle assimp::assimp lodsmith_flags)
add_dependencies(lodsmith_io lodsmith-assimp)

# lodsmith_job: the entry point for whole sweep jobs (proto spec in, artifacts out), shared by the
# CLI's sweep, the server's pool and lodsmith-worker. job/job.h is all the server includes.
find_package(OpenSSL REQUIRED)
add_library(lodsmith_job job/job.cpp)
target_include_directories(lodsmith_job PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lodsmith_job
  PUBLIC lodsmith_proto
  PRIVATE lodsmith_io OpenSSL::Crypto nlohmann_json::nlohmann_json lodsmith_flags)

# lodsmith-worker: the process shell around lodsmith_job for the Redis-fed pool (gRPC client,
# Redis stream consumer from the server library); no algorithm lives here.
add_executable(lodsmith-worker process/worker_main.cpp)
target_link_libraries(lodsmith-worker PRIVATE lodsmith_server_lib lodsmith_job lodsmith_io lodsmith_grpc CLI11::CLI11 lodsmith_flags)
