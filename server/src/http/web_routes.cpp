// The web app's routes: GET / redirects to /app (the page), and /app/FILE serves the files
// of web/ that the build embedded (web_assets.h). No API key: the pages hold no data; they ask for a key
// and send it with their API calls. A strict Content-Security-Policy keeps every script,
// style and connection on this origin (the app fetches nothing from elsewhere).
#include <map>

#include "crypto.h"
#include "http/service_impl.h"
#include "http/web_assets.h"

namespace flashmat::server {
namespace {

constexpr const char* kContentSecurityPolicy =
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'";

struct ServedAsset {
  const WebAsset* asset;
  std::string etag;
};

// Built once; the embedded files never change while the process runs.
const std::map<std::string, ServedAsset>& served_assets() {
  static const std::map<std::string, ServedAsset> assets = [] {
    std::map<std::string, ServedAsset> m;
    for (const WebAsset& a : web_assets()) {
      std::string bytes(reinterpret_cast<const char*>(a.data), a.size);
      m[a.name] = {&a, "\"" + sha256_hex(bytes).substr(0, 32) + "\""};
    }
    return m;
  }();
  return assets;
}

void serve_asset(const httplib::Request& req, httplib::Response& res, const std::string& name) {
  const auto& assets = served_assets();
  auto it = assets.find(name);
  if (it == assets.end())
    throw ApiError("not-found", "the web app has no file '" + printable(name) + "'");
  const ServedAsset& s = it->second;
  res.set_header("ETag", s.etag);
  // Revalidated on every load: an upgraded server's pages are picked up at once.
  res.set_header("Cache-Control", "no-cache");
  res.set_header("Content-Security-Policy", kContentSecurityPolicy);
  res.set_header("Referrer-Policy", "no-referrer");
  if (not_modified(req, s.etag)) {
    res.status = 304;
    return;
  }
  res.status = 200;
  res.set_content(reinterpret_cast<const char*>(s.asset->data), s.asset->size,
                  s.asset->content_type);
}

}  // namespace

// The web app's pages are not API paths (proto/api.h): only the server knows them.
constexpr const char* kAppPath = "/app";

void Service::Impl::register_web_routes() {
  route("GET", "/", false, [](const httplib::Request&, httplib::Response& res, const PathParams&) {
    res.status = 302;
    res.set_header("Location", kAppPath);
    res.set_header("Cache-Control", "no-cache");
  });
  route("GET", kAppPath, false,
        [](const httplib::Request& req, httplib::Response& res, const PathParams&) {
          serve_asset(req, res, "index.html");
        });
  route("GET", std::string(kAppPath) + "/{file}", false,
        [](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          serve_asset(req, res, p.at(0));
        });
}

}  // namespace flashmat::server
