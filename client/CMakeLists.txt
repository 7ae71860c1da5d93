# The command-line client.
#   flashmat_client   API client, batch, load test, the capture folder writer, CLI (torch-free;
#                     speaks only proto/ to the server)
#   flashmat          main over flashmat_client: starts in milliseconds, no torch
#   flashmat-capture  what `flashmat capture` runs: the network offline, no server (links the
#                     core and torch); built when the torch engine is
file(GLOB client_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(flashmat_client STATIC ${client_srcs})
add_library(flashmat::client ALIAS flashmat_client)
target_include_directories(flashmat_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flashmat_client
  PUBLIC flashmat_proto PkgConfig::HTTPLIB Threads::Threads
  PRIVATE flashmat_warnings)
flashmat_stamp_version(flashmat_client)

add_executable(flashmat ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
target_link_libraries(flashmat PRIVATE flashmat_client flashmat_warnings)
flashmat_tsan_serial_opencv(flashmat)

if(FLASHMAT_TORCH_ENGINE_TARGET)  # set by server/ when it builds the torch engine
  add_executable(flashmat-capture ${CMAKE_CURRENT_SOURCE_DIR}/offline/capture_main.cpp)
  target_link_libraries(flashmat-capture PRIVATE flashmat_client flashmat::capture flashmat::model
                        flashmat::export
                        flashmat_warnings)
  flashmat_use_torch_pch(flashmat-capture)
  flashmat_stamp_version(flashmat-capture)
  flashmat_tsan_serial_opencv(flashmat-capture)
endif()
