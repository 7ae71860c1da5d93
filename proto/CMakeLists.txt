# flashmat_proto: the API contract shared by the server and the client, as C++ types with JSON
# (de)serialisation, resource paths and problem types. proto/openapi.yaml documents the same
# contract for everyone else; it is embedded in the library (the server serves it) and
# tests/service checks that it agrees with the routes the server registers.
# Depends only on nlohmann-json, flashmat_base (errors, symmetries, capture geometry) and
# OpenSSL's libcrypto (SHA-256 for content hashes, which the server and the client must
# compute alike).
find_package(OpenSSL REQUIRED)
file(GLOB proto_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)

# Embed openapi.yaml as a raw string; re-run configure when it changes.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${CMAKE_CURRENT_SOURCE_DIR}/openapi.yaml)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/openapi.yaml FLASHMAT_OPENAPI_TEXT)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp CONTENT
"// Generated from proto/openapi.yaml by proto/CMakeLists.txt; do not edit.
#include \"flashmat/proto/api.h\"
namespace flashmat::proto {
const std::string& openapi_yaml() {
  static const std::string text = R\"FLASHMAT_OPENAPI(@FLASHMAT_OPENAPI_TEXT@)FLASHMAT_OPENAPI\";
  return text;
}
}  // namespace flashmat::proto
" @ONLY)

add_library(flashmat_proto STATIC ${proto_srcs} ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp)
add_library(flashmat::proto ALIAS flashmat_proto)
target_include_directories(flashmat_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flashmat_proto PUBLIC flashmat_base nlohmann_json::nlohmann_json
                      PRIVATE OpenSSL::Crypto flashmat_warnings)
