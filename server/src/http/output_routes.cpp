// Output routes: map PNGs, the network's input, previews, maps.zip and re-renders. Outputs of
// a capture never change, so each has a strong ETag and may be cached for good; a conditional
// GET that matches answers 304 without reading the bytes.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "crypto.h"
#include "engine/map_planes.h"  // svbrdf.bin, for 16-bit exports
#include "flashmat/export/export.h"
#include "flashmat/export/relief.h"
#include "http/service_impl.h"
#include "http/zip_writer.h"

namespace flashmat::server {
namespace {

constexpr const char* kImmutable = "private, max-age=31536000, immutable";

void require_done(const CaptureRecord& r, int retry_after_s) {
  if (r.state == proto::CaptureState::kFailed)
    throw ApiError("capture-failed",
                   "capture " + r.id + " failed: " + r.error_detail.value_or("processing failed"));
  if (r.state != proto::CaptureState::kDone)
    throw ApiError("capture-not-ready", "capture " + r.id + " is " + proto::state_name(r.state) +
                                            "; outputs exist once "
                                            "it is done")
        .header("Retry-After", std::to_string(retry_after_s));
}

std::array<double, 3> parse_point(const std::string& name, const std::string& text) {
  std::array<double, 3> p{};
  std::stringstream ss(text);
  std::string part;
  int n = 0;
  while (std::getline(ss, part, ',')) {
    char* end = nullptr;
    double v = part.empty() ? NAN : std::strtod(part.c_str(), &end);
    if (n >= 3 || !std::isfinite(v) || end != part.c_str() + part.size() || std::abs(v) > 100)
      throw ApiError(
          "invalid-parameter",
          name + " must be three numbers x,y,z within +-100, got '" + printable(text) + "'", name);
    p[n++] = v;
  }
  if (n != 3 || p[2] < 0.01)
    throw ApiError(
        "invalid-parameter",
        name + " must be x,y,z with z >= 0.01 (above the plane), got '" + printable(text) + "'",
        name);
  return p;
}

// 404 unless `name` is one of `names` (maps or previews); the detail lists the known ones.
void require_known(const std::vector<std::string>& names, const std::string& name,
                   const std::string& kind) {
  if (std::find(names.begin(), names.end(), name) != names.end()) return;
  std::string known;
  for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
  throw ApiError("not-found",
                 "no " + kind + " '" + printable(name) + "'; " + kind + "s are " + known);
}

std::string point_text(const std::array<double, 3>& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.9g,%.9g,%.9g", p[0], p[1], p[2]);
  return buf;
}

// The export's format and bit depth from its query, or a 400 naming the parameter.
std::pair<std::string, int> export_request(const httplib::Request& req) {
  const std::string format = req.has_param("format") ? req.get_param_value("format") : "";
  const auto& formats = proto::export_formats();
  if (std::find(formats.begin(), formats.end(), format) == formats.end()) {
    std::string known;
    for (const auto& f : formats) known += (known.empty() ? "" : ", ") + f;
    throw ApiError("invalid-parameter",
                   "format must be one of " + known + ", got '" + printable(format) + "'",
                   "format");
  }
  if (!req.has_param("bits")) return {format, proto::kDefaultExportBits};
  try {
    return {format, proto::parse_export_bits(req.get_param_value("bits"), format)};
  } catch (const Error& e) {
    throw ApiError("invalid-parameter",
                   std::string(e.what()) + ", got '" + printable(req.get_param_value("bits")) + "'",
                   "bits");
  }
}

}  // namespace

// For an answer made from stored outputs (the zip, exports): its ETag from theirs and what
// it is (`kind`, versioned), set on `res`; true (and 304) when the client has it already.
bool Service::Impl::derived_not_modified(const httplib::Request& req, httplib::Response& res,
                                         const std::string& id, const std::string& kind,
                                         const std::vector<std::string>& names) {
  Sha256 tag;
  tag.update(kind + "\n");
  for (const auto& n : names) tag.update(outputs.etag(id, n).value_or("-"));
  const std::string etag = "\"" + tag.hex().substr(0, 32) + "\"";
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", kImmutable);
  if (!not_modified(req, etag)) return false;
  res.status = 304;
  return true;
}

void Service::Impl::serve_output(const httplib::Request& req, httplib::Response& res,
                                 const std::string& id, const std::string& name) {
  check_query(req, {});
  CaptureRecord r = find_capture(id);
  require_done(r, config.retry_after_s);
  auto etag = outputs.etag(id, name);
  if (!etag) throw ApiError("not-found", "capture " + id + " has no " + name);
  res.set_header("ETag", *etag);
  res.set_header("Cache-Control", kImmutable);
  if (not_modified(req, *etag)) {
    res.status = 304;
    return;
  }
  auto out = outputs.get(id, name);
  if (!out) throw ApiError("not-found", "capture " + id + " has no " + name);
  res.status = 200;
  res.set_content(reinterpret_cast<const char*>(out->bytes.data()), out->bytes.size(),
                  out->content_type.c_str());
}

// Height and AO from the stored normals, made on request: deterministic, so their ETag
// follows from the normal map's.
void Service::Impl::serve_derived_map(const httplib::Request& req, httplib::Response& res,
                                      const std::string& id, const std::string& map) {
  check_query(req, {});
  CaptureRecord r = find_capture(id);
  require_done(r, config.retry_after_s);
  if (derived_not_modified(req, res, id, map + ".png v1", {map_output("normal")})) return;
  auto normal = outputs.get(id, map_output("normal"));
  if (!normal) throw ApiError("not-found", "capture " + id + " has no normal map");
  std::vector<uint8_t> png;
  if (map == "height") {
    HeightPng h = height_png(normal->bytes);
    char range[80];
    std::snprintf(range, sizeof range, "%.6g %.6g", h.min_plane_units, h.max_plane_units);
    res.set_header("Flashmat-Height-Range", range);
    png = std::move(h.png);
  } else {
    png = ambient_occlusion_png(normal->bytes);
  }
  res.status = 200;
  res.set_content(reinterpret_cast<const char*>(png.data()), png.size(), "image/png");
}

void Service::Impl::serve_maps_zip(const httplib::Request& req, httplib::Response& res,
                                   const std::string& id) {
  check_query(req, {});
  CaptureRecord r = find_capture(id);
  require_done(r, config.retry_after_s);
  std::vector<std::string> names;
  for (const auto& m : proto::map_names()) names.push_back(map_output(m));
  names.push_back(kInputOutput);
  if (derived_not_modified(req, res, id, "maps.zip v2", names)) return;
  ZipWriter zip;
  std::vector<uint8_t> normal;
  for (const auto& n : names) {
    auto out = outputs.get(id, n);
    if (!out) throw ApiError("not-found", "capture " + id + " has no " + n);
    zip.add(n, out->bytes);
    if (n == map_output("normal")) normal = out->bytes;
  }
  const ReliefPngs relief = relief_pngs(normal);
  const HeightPng& height = relief.height;
  zip.add("height.png", height.png);
  zip.add("ao.png", relief.ao);
  const nlohmann::json description = proto::capture_json(
      resource(r), std::array<double, 2>{height.min_plane_units, height.max_plane_units});
  zip.add("capture.json", description.dump(2));
  auto bytes = zip.finish();
  res.status = 200;
  res.set_header("Content-Disposition", "attachment; filename=\"" + id + ".zip\"");
  res.set_content(reinterpret_cast<const char*>(bytes.data()), bytes.size(),
                  "application/zip");
}

void Service::Impl::serve_export(const httplib::Request& req, httplib::Response& res,
                                 const std::string& id) {
  check_query(req, {"format", "bits"});
  const auto [format, bits] = export_request(req);
  CaptureRecord r = find_capture(id);
  require_done(r, config.retry_after_s);
  std::vector<std::string> names;
  for (const auto& m : proto::map_names()) names.push_back(map_output(m));
  if (bits == 16) names = {kSvbrdfOutput};  // the 16-bit planes the maps were made from
  if (derived_not_modified(req, res, id,
                           "export " + format + (bits == 16 ? " 16-bit" : "") + " v1", names))
    return;
  auto map_bytes = [&](const std::string& name) {
    auto out = outputs.get(id, map_output(name));
    if (!out) throw ApiError("not-found", "capture " + id + " has no " + name + " map");
    return out->bytes;
  };
  auto maps = [&] {
    return MapPngs{map_bytes("normal"), map_bytes("diffuse"), map_bytes("roughness"),
                   map_bytes("specular")};
  };
  const std::string file = proto::export_file_name(id, format, bits);
  res.status = 200;
  res.set_header("Content-Disposition", "attachment; filename=\"" + file + "\"");
  if (format == "glb") {
    GlbOptions options;
    options.name = "flashmat " + id;
    std::vector<uint8_t> glb = export_glb(maps(), options);
    res.set_content(reinterpret_cast<const char*>(glb.data()), glb.size(),
                    "model/gltf-binary");
    return;
  }
  // A PNG set for one tool, named after the capture (or its id), in a zip; 16-bit
  // sets from the stored full-precision planes rather than the 8-bit map PNGs.
  ZipWriter zip;
  const std::string set_name = r.params.name.value_or(id);
  std::vector<ExportFile> files;
  if (bits == 16) {
    auto blob = outputs.get(id, kSvbrdfOutput);
    if (!blob) throw ApiError("not-found", "capture " + id + " has no stored maps");
    MapPlanes planes = decode_svbrdf_blob(blob->bytes);
    files = export_map_set(MapFloats{planes.width, planes.height, std::move(planes.data)},
                           format, set_name, 16);
  } else {
    files = export_map_set(maps(), format, set_name);
  }
  for (const auto& f : files) zip.add(f.name, f.bytes);
  auto bytes = zip.finish();
  res.set_content(reinterpret_cast<const char*>(bytes.data()), bytes.size(),
                  "application/zip");
}

void Service::Impl::serve_render(const httplib::Request& req, httplib::Response& res,
                                 const std::string& id) {
  check_query(req, {"light", "view", "intensity"});
  CaptureRecord r = find_capture(id);
  require_done(r, config.retry_after_s);
  RenderRequest rr = flash_render();
  if (req.has_param("light")) rr.light = parse_point("light", req.get_param_value("light"));
  if (req.has_param("view")) rr.view = parse_point("view", req.get_param_value("view"));
  if (req.has_param("intensity")) {
    std::string text = req.get_param_value("intensity");
    char* end = nullptr;
    double v = text.empty() ? NAN : std::strtod(text.c_str(), &end);
    if (!std::isfinite(v) || end != text.c_str() + text.size() || v <= 0 || v > 1e6)
      throw ApiError(
          "invalid-parameter",
          "intensity must be a number in (0, 1e6], got '" + printable(text) + "'",
          "intensity");
    rr.intensity = v;
  }
  auto blob_etag = outputs.etag(id, kSvbrdfOutput);
  if (!blob_etag) throw ApiError("not-found", "capture " + id + " has no stored maps");
  // Rendering is deterministic: the ETag follows from the maps and the request.
  std::string etag = "\"" +
                     sha256_hex(*blob_etag + "|" + point_text(rr.light) + "|" +
                                point_text(rr.view) + "|" + std::to_string(rr.intensity))
                         .substr(0, 32) +
                     "\"";
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", kImmutable);
  if (not_modified(req, etag)) {
    res.status = 304;
    return;
  }
  auto blob = outputs.get(id, kSvbrdfOutput);
  if (!blob) throw ApiError("not-found", "capture " + id + " has no stored maps");
  auto png = engine->render(blob->bytes, rr);
  res.status = 200;
  res.set_content(reinterpret_cast<const char*>(png.data()), png.size(), "image/png");
}

// Paths from proto's own path functions, with the OpenAPI placeholders as their arguments.
void Service::Impl::register_output_routes() {
  route("GET", proto::map_path("{id}", "{map}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          const auto& derived = proto::derived_map_names();
          if (std::find(derived.begin(), derived.end(), p.at(1)) != derived.end())
            return serve_derived_map(req, res, p.at(0), p.at(1));
          std::vector<std::string> known = proto::map_names();
          known.insert(known.end(), derived.begin(), derived.end());
          require_known(known, p.at(1), "map");
          serve_output(req, res, p.at(0), map_output(p.at(1)));
        });
  route("GET", proto::input_path("{id}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          serve_output(req, res, p.at(0), kInputOutput);
        });
  route("GET", proto::preview_path("{id}", "{preview}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          require_known(proto::preview_names(), p.at(1), "preview");
          serve_output(req, res, p.at(0), preview_output(p.at(1)));
        });
  route("GET", proto::zip_path("{id}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          serve_maps_zip(req, res, p.at(0));
        });
  route("GET", proto::capture_path("{id}") + "/export", true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          serve_export(req, res, p.at(0));
        });
  route("GET", proto::render_path("{id}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          serve_render(req, res, p.at(0));
        });
}

}  // namespace flashmat::server
