# flashmat_base: what every part of flashmat shares and none of them owns, torch-free and
# dependency-free: typed errors (error.h), the capture geometry and its constants
# (capture_geometry.h), the symmetrised-prediction setting (symmetries.h), the progress bar
# of long command-line jobs (progress.h), the command-line argument reader of every program
# (args.h), atomic whole-file writes (file_io.h) and how freed
# memory is kept (memory.h). proto, capture, the client, the server and every core
# module link it; it links nothing of flashmat.
file(GLOB base_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(flashmat_base STATIC ${base_srcs})
add_library(flashmat::base ALIAS flashmat_base)
target_include_directories(flashmat_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flashmat_base PRIVATE flashmat_warnings)
