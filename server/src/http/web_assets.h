// The web app's files (web/), embedded in the server binary at build time by
// cmake/EmbedWebAssets.cmake. Immutable after static initialisation; safe from any thread.
#pragma once

#include <cstddef>
#include <vector>

namespace flashmat::server {

struct WebAsset {
  const char* name;          // file name under web/, e.g. "app.js"
  const char* content_type;  // with charset for text
  const unsigned char* data;
  size_t size;
};

const std::vector<WebAsset>& web_assets();

}  // namespace flashmat::server
