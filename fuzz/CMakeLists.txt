# libFuzzer targets (issue 18): a project of its own, built with Debian's clang, with ASan and
# UBSan, from the same sources the service compiles.
#   photo_fuzz        photo sniffing, header walk, decoding and preparation (core/src/photo)
#   params_fuzz       capture request parameters (proto/src/params.cpp), with a round trip
#   safetensors_fuzz  the safetensors header and layout checks (core/src/model/safetensors.cpp)
#   dataset_fuzz      the paper's dataset format reader (core/src/maps/map_io.cpp); the only
#                     target that links LibTorch (uninstrumented: the checks cover our code)
# Build and run: fuzz/run.sh (see its header).
cmake_minimum_required(VERSION 3.18)
project(flashmat_fuzz CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "libFuzzer needs clang: CXX=clang++ cmake -S fuzz -B build-fuzz")
endif()

find_package(OpenCV REQUIRED core imgproc imgcodecs)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EXIF REQUIRED IMPORTED_TARGET libexif)
pkg_check_modules(HEIF REQUIRED IMPORTED_TARGET libheif)
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(nlohmann_json REQUIRED)

set(root ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(sanitize -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_compile_options(-g -O1 ${sanitize} -fsanitize=fuzzer-no-link)
add_link_options(${sanitize})
include_directories(${root}/base/include ${root}/core/include ${root}/proto/include)

file(GLOB photo_srcs ${root}/core/src/photo/*.cpp)
add_executable(photo_fuzz photo_fuzz.cpp ${photo_srcs})
target_include_directories(photo_fuzz SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(photo_fuzz PRIVATE ${OpenCV_LIBS} PkgConfig::EXIF PkgConfig::HEIF JPEG::JPEG PNG::PNG
                      -fsanitize=fuzzer)

add_executable(params_fuzz params_fuzz.cpp ${root}/proto/src/params.cpp ${root}/proto/src/paths.cpp)
target_link_libraries(params_fuzz PRIVATE nlohmann_json::nlohmann_json -fsanitize=fuzzer)

add_executable(safetensors_fuzz safetensors_fuzz.cpp ${root}/core/src/model/safetensors.cpp)
target_link_libraries(safetensors_fuzz PRIVATE nlohmann_json::nlohmann_json -fsanitize=fuzzer)

find_package(Torch REQUIRED)
add_executable(dataset_fuzz dataset_fuzz.cpp ${root}/core/src/maps/map_io.cpp
               ${root}/core/src/maps/svbrdf.cpp ${root}/core/src/photo/srgb.cpp
               ${root}/core/src/photo/png_encode.cpp ${root}/base/src/file_io.cpp)
target_include_directories(dataset_fuzz SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_compile_options(dataset_fuzz PRIVATE ${TORCH_CXX_FLAGS})
target_link_libraries(dataset_fuzz PRIVATE ${TORCH_LIBRARIES} ${OpenCV_LIBS} -fsanitize=fuzzer)
