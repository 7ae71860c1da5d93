# Shared build settings: one warnings target, one torch precompiled header, and a helper that
# turns a module folder into a static library, so modules build (and fail) independently.

add_library(flashmat_warnings INTERFACE)
target_compile_options(flashmat_warnings INTERFACE -Wall -Wextra)

# flashmat_add_module(NAME DIR [TORCH] [DEPS ...]): library flashmat_NAME from DIR/*.cpp,
# aliased flashmat::NAME, public headers in core/include.
function(flashmat_add_module name dir)
  cmake_parse_arguments(M "TORCH" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(NOT srcs)
    add_library(flashmat_${name} INTERFACE)
    target_include_directories(flashmat_${name} INTERFACE ${PROJECT_SOURCE_DIR}/core/include)
    target_link_libraries(flashmat_${name} INTERFACE ${M_DEPS})
  else()
    add_library(flashmat_${name} STATIC ${srcs})
    target_include_directories(flashmat_${name} PUBLIC ${PROJECT_SOURCE_DIR}/core/include)
    target_link_libraries(flashmat_${name} PUBLIC ${M_DEPS} PRIVATE flashmat_warnings)
    set_target_properties(flashmat_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    if(M_TORCH)
      flashmat_use_torch_pch(flashmat_${name})
    endif()
  endif()
  add_library(flashmat::${name} ALIAS flashmat_${name})
endfunction()

# Torch headers cost ~25 s per translation unit; one precompiled header keeps that to once.
function(flashmat_use_torch_pch target)
  target_link_libraries(${target} PUBLIC ${TORCH_LIBRARIES})
  target_compile_options(${target} PRIVATE ${TORCH_CXX_FLAGS})
  target_precompile_headers(${target} PRIVATE <torch/torch.h>)
endfunction()

# flashmat_add_test(NAME DIR DEPS...): one GoogleTest executable per test folder.
function(flashmat_add_test name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${name} ${srcs})
  target_link_libraries(test_${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main flashmat_warnings)
  target_compile_definitions(test_${name} PRIVATE
    FLASHMAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FLASHMAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME ${name} COMMAND test_${name} --gtest_brief=1)
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
endfunction()
