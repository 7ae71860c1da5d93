cmake_minimum_required(VERSION 3.18)
project(flashmat VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the network and the generators are far too slow in Debug.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FLASHMAT_BUILD_TESTS "Build the GoogleTest suites" ON)
option(FLASHMAT_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(FLASHMAT_BUILD_SERVICE "Build the HTTP server and the CLI client" ON)
# Sanitizer builds of the whole tree (deploy/sanitize.sh): "address,undefined" or "thread".
# Set on every target, the torch PCH included, so one PCH still fits every translation unit.
set(FLASHMAT_SANITIZE "" CACHE STRING "Sanitizers for every target: address,undefined | thread")
if(FLASHMAT_SANITIZE)
  add_compile_options(-fsanitize=${FLASHMAT_SANITIZE} -fno-omit-frame-pointer -g)
  if(FLASHMAT_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
  add_link_options(-fsanitize=${FLASHMAT_SANITIZE})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

# Torch: Debian's CPU LibTorch by default; point CMAKE_PREFIX_PATH at a CUDA LibTorch
# (python3 -c 'import torch; print(torch.utils.cmake_prefix_path)') to build for a GPU.
find_package(Torch REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(JPEG REQUIRED)  # JPEG pixels: libjpeg reports a scan shorter than its frame
find_package(PNG REQUIRED)   # PNG pixels: libpng with its warnings kept out of stderr
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)  # weights metadata (core) and the API contract (proto)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EXIF REQUIRED IMPORTED_TARGET libexif)
pkg_check_modules(HEIF REQUIRED IMPORTED_TARGET libheif)  # HEIC, the iPhone's default format
include(FlashmatTargets)  # after find_package(Torch): it builds the torch PCH

# Default model shipped in the repository; the core, server and CLI load it unless told otherwise.
set(FLASHMAT_DEFAULT_MODEL "${CMAKE_CURRENT_SOURCE_DIR}/models/default.safetensors"
    CACHE FILEPATH "Weights loaded when no --model is given")

add_subdirectory(base)
add_subdirectory(core)
if(FLASHMAT_BUILD_SERVICE)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  find_package(SQLite3 REQUIRED)
  add_subdirectory(proto)
  add_subdirectory(capture)
  add_subdirectory(server)
  add_subdirectory(client)
endif()
if(FLASHMAT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(FLASHMAT_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
