# The capture service.
#   flashmat_service       everything but main (torch-free, so the service tests build and link
#                          fast), in folders of src/ with private headers:
#                            http/    the routes, the router, refusals, CORS, the output cache
#                            store/   the capture store: SQLite and PostgreSQL, API keys, schemas
#                            engine/  the engine interface's helpers and the fake engines
#                            jobs/    the job queue and the inference workers
#                          and at src/ itself what several folders use (crypto, metrics,
#                          options). Public (include/): service, options, engines, log.
#                          The dependencies run http -> jobs -> store, engine; never engine ->
#                          store.
#   flashmat_engine_torch  the real engine over flashmat::Predictor and flashmat::render; the only
#                          server code that sees torch. Built unless FLASHMAT_TORCH_ENGINE=OFF.
#   flashmat-server        main: flags, `keys` subcommands, signals.
find_package(OpenSSL REQUIRED)  # SHA-256 and random tokens (cpp-httplib links it anyway)
find_package(ZLIB REQUIRED)     # CRC-32 for maps.zip
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)  # the PostgreSQL store (libpq-dev)

file(GLOB_RECURSE service_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# The web app (web/) compiled into the server: regenerated whenever one of its files changes.
file(GLOB web_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DWEB_DIR=${PROJECT_SOURCE_DIR}/web
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedWebAssets.cmake
  DEPENDS ${web_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedWebAssets.cmake
  COMMENT "Embedding the web app")
add_library(flashmat_service STATIC ${service_srcs} ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
target_include_directories(flashmat_service PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
add_library(flashmat::service ALIAS flashmat_service)
target_include_directories(flashmat_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flashmat_service
  PUBLIC flashmat_proto flashmat_capture flashmat_photo flashmat_export PkgConfig::HTTPLIB SQLite::SQLite3 Threads::Threads
  PRIVATE OpenSSL::Crypto ZLIB::ZLIB PkgConfig::LIBPQ flashmat_warnings)

# The torch engine needs torch; OFF gives a server with only the fake engines (fast builds).
option(FLASHMAT_TORCH_ENGINE "Build the server's torch engine" ON)
set(build_torch_engine ${FLASHMAT_TORCH_ENGINE})
if(build_torch_engine)
  add_library(flashmat_engine_torch STATIC ${CMAKE_CURRENT_SOURCE_DIR}/torch/torch_engine.cpp)
  target_link_libraries(flashmat_engine_torch PUBLIC flashmat_service flashmat::model flashmat::render
                        PRIVATE flashmat_warnings)
  target_include_directories(flashmat_engine_torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  flashmat_use_torch_pch(flashmat_engine_torch)
  target_compile_definitions(flashmat_engine_torch PUBLIC FLASHMAT_HAS_TORCH_ENGINE=1)
  set(FLASHMAT_TORCH_ENGINE_TARGET flashmat_engine_torch PARENT_SCOPE)
  set(engine_lib flashmat_engine_torch)
else()
  message(STATUS "flashmat-server: torch engine off; only the fake engines")
  set(engine_lib "")
endif()

add_executable(flashmat-server ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
target_link_libraries(flashmat-server PRIVATE flashmat_service ${engine_lib} flashmat_warnings)
target_include_directories(flashmat-server PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)  # keys: the store
flashmat_stamp_version(flashmat-server)
flashmat_tsan_serial_opencv(flashmat-server)

# The service tests spawn flashmat-server and flashmat, and ask the core tools for --version;
# make `--target test_service` build them all.
# test_service is created later (tests/), hence the deferred call.
function(flashmat_service_test_deps)
  if(TARGET test_service)
    add_dependencies(test_service flashmat-server)
    foreach(client flashmat flashmat-capture flashmat-synth flashmat-train flashmat-eval)
      if(TARGET ${client})
        add_dependencies(test_service ${client})
      endif()
    endforeach()
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL flashmat_service_test_deps)
