cmake_minimum_required(VERSION 3.25)
project(lodsmith VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(LODSMITH_BUILD_TESTS "Build the tests" ON)
option(LODSMITH_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

# Dependencies: Debian packages, installed by deploy/setup.sh.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# OpenImageIO's CMake config is broken on Debian 12: link it through pkg-config.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(draco REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(meshoptimizer REQUIRED)
if(LODSMITH_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()

add_library(lodsmith_warnings INTERFACE)
target_compile_options(lodsmith_warnings INTERFACE -Wall -Wextra -Wshadow)
if(LODSMITH_SANITIZE)
  target_compile_options(lodsmith_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(lodsmith_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(worker)
add_subdirectory(client)

if(LODSMITH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
