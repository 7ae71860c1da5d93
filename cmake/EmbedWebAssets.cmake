# Build-time script (server/CMakeLists.txt runs it whenever a file in web/ changes): writes a
# C++ source holding every file of the web app as bytes, so flashmat-server serves its pages
# from the binary with nothing to install beside it.
#   cmake -DWEB_DIR=... -DOUT=... -P EmbedWebAssets.cmake
file(GLOB files RELATIVE ${WEB_DIR} ${WEB_DIR}/*.html ${WEB_DIR}/*.js ${WEB_DIR}/*.css ${WEB_DIR}/*.svg)
list(SORT files)
set(arrays "")
set(table "")
set(i 0)
foreach(name IN LISTS files)
  file(READ ${WEB_DIR}/${name} hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
  string(REGEX MATCH "[^.]+$" ext "${name}")
  if(ext STREQUAL "html")
    set(type "text/html; charset=utf-8")
  elseif(ext STREQUAL "js")
    set(type "text/javascript; charset=utf-8")
  elseif(ext STREQUAL "css")
    set(type "text/css; charset=utf-8")
  else()
    set(type "image/svg+xml")
  endif()
  string(APPEND arrays "const unsigned char k${i}[] = {${bytes}};\n")
  string(APPEND table "      {\"${name}\", \"${type}\", k${i}, sizeof k${i}},\n")
  math(EXPR i "${i} + 1")
endforeach()
file(WRITE ${OUT} "// Generated from web/ by cmake/EmbedWebAssets.cmake; do not edit.
#include \"http/web_assets.h\"

namespace flashmat::server {
namespace {
${arrays}}  // namespace

const std::vector<WebAsset>& web_assets() {
  static const std::vector<WebAsset> assets = {
${table}  };
  return assets;
}

}  // namespace flashmat::server
")
