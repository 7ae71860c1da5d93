# The core library, one static library per module so each builds and is tested on its own.
#   maps    SVBRDF type, network encoding, PNG and dataset I/O (photo for sRGB)
#   render  GGX microfacet functions and the differentiable renderer
#   photo   decoding and preparing phone flash photos (OpenCV, libjpeg, libpng, libheif, libexif; no torch)
#   synth   procedural materials, mixing and synthetic flash photos
#   model   network, weights files, inference (with refine's upsampling): what serving links
#   refine  the predicted maps against their photo: photo-guided upsampling, refinement (render)
#   train   rendering loss, training, evaluation (uses synth, model and refine)
#   export  glb and other formats from the stored map PNGs (OpenCV, JSON; no torch)
flashmat_add_module(photo ${CMAKE_CURRENT_SOURCE_DIR}/src/photo
  DEPS ${OpenCV_LIBS} PkgConfig::EXIF PkgConfig::HEIF JPEG::JPEG PNG::PNG SYSTEM_INCLUDES ${OpenCV_INCLUDE_DIRS})
flashmat_add_module(export ${CMAKE_CURRENT_SOURCE_DIR}/src/export
  DEPS flashmat_photo ${OpenCV_LIBS} nlohmann_json::nlohmann_json SYSTEM_INCLUDES ${OpenCV_INCLUDE_DIRS})
flashmat_add_module(maps ${CMAKE_CURRENT_SOURCE_DIR}/src/maps TORCH DEPS flashmat_photo ${OpenCV_LIBS})
flashmat_add_module(render ${CMAKE_CURRENT_SOURCE_DIR}/src/render TORCH DEPS flashmat_maps)
# The fused render kernels are written for the vectoriser (see render_fused.cpp): their loops
# need `omp simd`, sqrt without errno and selects the compiler may evaluate eagerly (no FP
# traps); flags that would not match the shared PCH, so this file compiles without it.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/render/render_fused.cpp PROPERTIES
  COMPILE_OPTIONS "-fopenmp-simd;-fno-math-errno;-fno-trapping-math" SKIP_PRECOMPILE_HEADERS ON)
flashmat_add_module(synth ${CMAKE_CURRENT_SOURCE_DIR}/src/synth TORCH DEPS flashmat_render)
flashmat_add_module(refine ${CMAKE_CURRENT_SOURCE_DIR}/src/refine TORCH DEPS flashmat_render)
flashmat_add_module(model ${CMAKE_CURRENT_SOURCE_DIR}/src/model TORCH
  DEPS flashmat_maps flashmat_photo flashmat_refine Threads::Threads
  DEFINES FLASHMAT_DEFAULT_MODEL="${FLASHMAT_DEFAULT_MODEL}")
target_link_libraries(flashmat_model PRIVATE nlohmann_json::nlohmann_json)  # weights file header
flashmat_add_module(train ${CMAKE_CURRENT_SOURCE_DIR}/src/train TORCH
  DEPS flashmat_model flashmat_synth flashmat_refine flashmat_photo Threads::Threads)
target_link_libraries(flashmat_train PRIVATE nlohmann_json::nlohmann_json)  # metrics.json

# Everything: the tools, tests and benchmarks. Serving links flashmat::model instead.
add_library(flashmat_core INTERFACE)
target_link_libraries(flashmat_core INTERFACE flashmat_train flashmat_model flashmat_synth
  flashmat_refine
  flashmat_render flashmat_maps flashmat_photo flashmat_export)
add_library(flashmat::core ALIAS flashmat_core)

# Thin command-line tools over the library: tools/<name>_main.cpp -> flashmat-<name>.
file(GLOB tool_mains CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*_main.cpp)
foreach(main ${tool_mains})
  get_filename_component(stem ${main} NAME_WE)
  string(REPLACE "_main" "" tool ${stem})
  add_executable(flashmat-${tool} ${main})
  target_link_libraries(flashmat-${tool} PRIVATE flashmat_core flashmat_warnings)
  flashmat_use_torch_pch(flashmat-${tool})
  flashmat_stamp_version(flashmat-${tool})
  flashmat_tsan_serial_opencv(flashmat-${tool})
endforeach()
