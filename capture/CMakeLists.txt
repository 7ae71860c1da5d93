# flashmat_capture: the capture pipeline's shared steps (capture/include/flashmat/capture),
# between core and the programs that capture: the server's engines and `flashmat capture`.
# capture.h: photo options from the parameters, the photo summary; previews.h: the render
# scenes (the flash, the previews). Torch-free: core's photo module, proto and base.
file(GLOB capture_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(flashmat_capture STATIC ${capture_srcs})
add_library(flashmat::capture ALIAS flashmat_capture)
target_include_directories(flashmat_capture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flashmat_capture PUBLIC flashmat::photo flashmat_proto PRIVATE flashmat_warnings)
