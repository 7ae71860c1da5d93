// Resource paths, capture ids and problem types: names both sides must spell the same way.
#include "flashmat/proto/api.h"

#include "flashmat/base/error.h"

namespace flashmat::proto {

const char* state_name(CaptureState state) {
  switch (state) {
    case CaptureState::kQueued:
      return "queued";
    case CaptureState::kRunning:
      return "running";
    case CaptureState::kDone:
      return "done";
    case CaptureState::kFailed:
      return "failed";
  }
  return "queued";
}

std::optional<CaptureState> parse_state(const std::string& name) {
  for (auto s :
       {CaptureState::kQueued, CaptureState::kRunning, CaptureState::kDone, CaptureState::kFailed})
    if (name == state_name(s)) return s;
  return std::nullopt;
}

const std::vector<std::string>& map_names() {
  static const std::vector<std::string> names = {"normal", "diffuse", "roughness", "specular"};
  return names;
}

const std::vector<std::string>& derived_map_names() {
  static const std::vector<std::string> names = {"height", "ao"};
  return names;
}

const std::vector<std::string>& preview_names() {
  static const std::vector<std::string> names = {"flash", "raking", "top", "tiled"};
  return names;
}

const std::vector<std::string>& export_formats() {
  static const std::vector<std::string> formats = {"glb", "mtlx", "unreal", "unity", "blender"};
  return formats;
}

int parse_export_bits(const std::string& text, const std::string& format) {
  if (text != "8" && text != "16")
    throw Error(ErrorCode::kInvalidArgument, "bits must be 8 or 16");
  if (text == "16" && format == "glb")
    throw Error(ErrorCode::kInvalidArgument,
                "bits=16 is for the PNG sets (mtlx, unreal, unity, blender); glb embeds 8-bit PNGs");
  return text == "16" ? 16 : 8;
}

std::string export_file_name(const std::string& id, const std::string& format, int bits) {
  if (format == "glb") return id + ".glb";
  return id + "-" + format + (bits == 16 ? "-16bit" : "") + ".zip";
}

std::string captures_path() { return std::string(kApiPrefix) + "/captures"; }
std::string capture_path(const std::string& id) { return captures_path() + "/" + id; }
std::string map_path(const std::string& id, const std::string& map) {
  return capture_path(id) + "/maps/" + map + ".png";
}
std::string input_path(const std::string& id) { return capture_path(id) + "/input.png"; }
std::string zip_path(const std::string& id) { return capture_path(id) + "/maps.zip"; }
std::string render_path(const std::string& id) { return capture_path(id) + "/render.png"; }
std::string export_path(const std::string& id, const std::string& format, int bits) {
  return capture_path(id) + "/export?format=" + format + (bits == 16 ? "&bits=16" : "");
}
std::string preview_path(const std::string& id, const std::string& preview) {
  return capture_path(id) + "/renders/" + preview + ".png";
}

std::string openapi_path() { return std::string(kApiPrefix) + "/openapi.yaml"; }
std::string health_path() { return "/healthz"; }
std::string readiness_path() { return "/readyz"; }
std::string metrics_path() { return "/metrics"; }

std::map<std::string, std::string> capture_links(const std::string& id, CaptureState state) {
  std::map<std::string, std::string> links = {{"self", capture_path(id)}};
  if (state == CaptureState::kDone) {
    links["input"] = input_path(id);
    for (const auto& m : map_names()) links[m] = map_path(id, m);
    for (const auto& m : derived_map_names()) links[m] = map_path(id, m);
    for (const auto& p : preview_names()) links["render_" + p] = preview_path(id, p);
    links["zip"] = zip_path(id);
    links["render"] = render_path(id);
    for (const auto& f : export_formats()) links["export_" + f] = export_path(id, f);
  }
  return links;
}

bool valid_capture_id(const std::string& id) {
  if (id.size() != 30 || id.compare(0, 4, "cap_") != 0) return false;
  for (size_t i = 4; i < id.size(); ++i) {
    char c = id[i];
    if (!((c >= 'a' && c <= 'z') || (c >= '2' && c <= '7'))) return false;
  }
  return true;
}

namespace {
constexpr const char* kProblemPrefix = "urn:flashmat:problem:";
}

std::string problem_type(const std::string& slug) { return kProblemPrefix + slug; }

std::string printable(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (out.size() >= 64) return out + "...";
    out += (c >= 0x20 && c < 0x7f) ? c : '?';
  }
  return out;
}

std::string problem_slug(const std::string& type) {
  const std::string prefix = kProblemPrefix;
  if (type.compare(0, prefix.size(), prefix) != 0) return "";
  return type.substr(prefix.size());
}

}  // namespace flashmat::proto
