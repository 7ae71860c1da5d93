# Shared build settings: one warnings target, one torch precompiled header, and a helper that
# turns a module folder into a static library, so modules build (and fail) independently.

add_library(flashmat_warnings INTERFACE)
target_compile_options(flashmat_warnings INTERFACE -Wall -Wextra)

# flashmat_add_module(NAME DIR [TORCH] [DEPS ...] [DEFINES ...] [SYSTEM_INCLUDES ...]):
# library flashmat_NAME from DIR/*.cpp, aliased flashmat::NAME, public headers in
# core/include/flashmat/NAME; every module links flashmat_base.
function(flashmat_add_module name dir)
  cmake_parse_arguments(M "TORCH" "" "DEPS;DEFINES;SYSTEM_INCLUDES" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(NOT srcs)
    # Not written yet: an interface library keeps the dependency graph valid.
    add_library(flashmat_${name} INTERFACE)
    set(scope INTERFACE)
  else()
    add_library(flashmat_${name} STATIC ${srcs})
    set(scope PUBLIC)
    target_link_libraries(flashmat_${name} PRIVATE flashmat_warnings)
    if(M_TORCH)
      flashmat_use_torch_pch(flashmat_${name})
    endif()
  endif()
  target_include_directories(flashmat_${name} ${scope} ${PROJECT_SOURCE_DIR}/core/include)
  target_include_directories(flashmat_${name} SYSTEM ${scope} ${M_SYSTEM_INCLUDES})
  target_link_libraries(flashmat_${name} ${scope} flashmat_base ${M_DEPS})
  target_compile_definitions(flashmat_${name} ${scope} ${M_DEFINES})
  if(M_TORCH AND NOT srcs)
    target_link_libraries(flashmat_${name} INTERFACE ${TORCH_LIBRARIES})
  endif()
  add_library(flashmat::${name} ALIAS flashmat_${name})
endfunction()

# Torch headers cost ~25 s per translation unit; one precompiled header, built once and reused
# by every torch target (libraries, tests, tools, benchmarks), keeps that to once per build.
# One PCH needs one set of code-generation flags: everything keeps the compiler's default (PIE
# on Debian), so do not set POSITION_INDEPENDENT_CODE on individual targets.
# CONFIGURE, not WRITE: it leaves an unchanged file's timestamp alone, so re-running CMake does
# not recompile this translation unit.
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/torch_pch.cpp
     CONTENT "// translation unit that owns the torch PCH\n")
add_library(flashmat_torch_pch OBJECT ${CMAKE_BINARY_DIR}/torch_pch.cpp)
target_link_libraries(flashmat_torch_pch PUBLIC ${TORCH_LIBRARIES})
target_compile_options(flashmat_torch_pch PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(flashmat_torch_pch PRIVATE <torch/torch.h>)

function(flashmat_use_torch_pch target)
  target_link_libraries(${target} PUBLIC ${TORCH_LIBRARIES})
  target_compile_options(${target} PRIVATE ${TORCH_CXX_FLAGS})
  target_precompile_headers(${target} REUSE_FROM flashmat_torch_pch)
endfunction()

# flashmat_stamp_version(TARGET): FLASHMAT_VERSION, the project() version, for a binary's
# --version; set per binary so that a version bump recompiles only the mains.
function(flashmat_stamp_version target)
  target_compile_definitions(${target} PRIVATE FLASHMAT_VERSION="${PROJECT_VERSION}")
endfunction()

# flashmat_tsan_serial_opencv(TARGET): in ThreadSanitizer builds, the program runs OpenCV's
# loops serially (cmake/tsan_serial_opencv.cpp says why). Every program the tests run needs
# it, the server and the CLI as much as the test programs.
function(flashmat_tsan_serial_opencv target)
  if(FLASHMAT_SANITIZE MATCHES "thread")
    target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/cmake/tsan_serial_opencv.cpp)
    target_link_libraries(${target} PRIVATE opencv_core)
  endif()
endfunction()

# flashmat_add_test(NAME DIR [TORCH] DEPS...): one GoogleTest executable per test folder.
function(flashmat_add_test name dir)
  cmake_parse_arguments(T "TORCH" "" "" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${name} ${srcs})
  flashmat_tsan_serial_opencv(test_${name})
  target_link_libraries(test_${name} PRIVATE ${T_UNPARSED_ARGUMENTS} GTest::gtest GTest::gtest_main
                        flashmat_warnings)
  if(T_TORCH)
    flashmat_use_torch_pch(test_${name})
  endif()
  target_compile_definitions(test_${name} PRIVATE
    FLASHMAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FLASHMAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME ${name} COMMAND test_${name} --gtest_brief=1)
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
endfunction()
