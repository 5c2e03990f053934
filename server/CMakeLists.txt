# lodsmith-server: transport (gRPC callback API), jobs (SQLite), blobs (filesystem CAS), the
# embedded worker pool, metrics. It reaches the pipeline only through worker/job/job.h.
find_package(SQLite3 REQUIRED)
find_package(spdlog REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(HIREDIS REQUIRED IMPORTED_TARGET hiredis)
add_library(lodsmith_server_lib
  cas.cpp
  data_lock.cpp
  store.cpp
  pool.cpp
  jobs.cpp
  service.cpp
  upload.cpp
  redis_queue.cpp
  metrics.cpp
)
target_include_directories(lodsmith_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lodsmith_server_lib
  PUBLIC lodsmith_job lodsmith_grpc SQLite::SQLite3 spdlog::spdlog OpenSSL::Crypto
  PRIVATE PkgConfig::HTTPLIB PkgConfig::HIREDIS lodsmith_flags)

add_executable(lodsmith-server main.cpp)
target_link_libraries(lodsmith-server PRIVATE lodsmith_server_lib gRPC::grpc++_reflection CLI11::CLI11 lodsmith_flags)
