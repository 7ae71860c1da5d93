// JSON forms of the API types. Absent optionals are omitted; readers ignore unknown fields and
// take defaults for missing ones, so either side can add fields without breaking the other.
#include "flashmat/proto/api.h"

namespace flashmat::proto {
namespace {

using nlohmann::json;

template <typename T>
void put(json& j, const char* key, const std::optional<T>& v) {
  if (v) j[key] = *v;
}

template <typename T>
void get(const json& j, const char* key, T& out) {
  auto it = j.find(key);
  if (it != j.end() && !it->is_null()) out = it->template get<T>();
}

template <typename T>
void get(const json& j, const char* key, std::optional<T>& out) {
  auto it = j.find(key);
  if (it != j.end() && !it->is_null())
    out = it->template get<T>();
  else
    out.reset();
}

}  // namespace

void to_json(json& j, const CaptureParams& v) {
  j = json{{"linear", v.linear}, {"resolution", v.resolution}};
  put(j, "fov_degrees", v.fov_degrees);
  put(j, "focal_length_35mm", v.focal_length_35mm);
}

void from_json(const json& j, CaptureParams& v) {
  v = CaptureParams{};
  get(j, "fov_degrees", v.fov_degrees);
  get(j, "focal_length_35mm", v.focal_length_35mm);
  get(j, "linear", v.linear);
  get(j, "resolution", v.resolution);
}

void to_json(json& j, const PhotoSummary& v) {
  j = json{{"format", v.format},
           {"width", v.width},
           {"height", v.height},
           {"exif_orientation", v.exif_orientation},
           {"fov_degrees", v.fov_degrees},
           {"fov_source", v.fov_source},
           {"crop_side", v.crop_side},
           {"crop_clamped", v.crop_clamped},
           {"bytes", v.bytes},
           {"content_type", v.content_type}};
}

void from_json(const json& j, PhotoSummary& v) {
  v = PhotoSummary{};
  get(j, "format", v.format);
  get(j, "width", v.width);
  get(j, "height", v.height);
  get(j, "exif_orientation", v.exif_orientation);
  get(j, "fov_degrees", v.fov_degrees);
  get(j, "fov_source", v.fov_source);
  get(j, "crop_side", v.crop_side);
  get(j, "crop_clamped", v.crop_clamped);
  get(j, "bytes", v.bytes);
  get(j, "content_type", v.content_type);
}

void to_json(json& j, const Problem& v) {
  j = json{{"type", v.type}, {"title", v.title}, {"status", v.status}, {"detail", v.detail}};
  if (!v.instance.empty()) j["instance"] = v.instance;
  if (!v.request_id.empty()) j["request_id"] = v.request_id;
  put(j, "parameter", v.parameter);
}

void from_json(const json& j, Problem& v) {
  v = Problem{};
  get(j, "type", v.type);
  get(j, "title", v.title);
  get(j, "status", v.status);
  get(j, "detail", v.detail);
  get(j, "instance", v.instance);
  get(j, "request_id", v.request_id);
  get(j, "parameter", v.parameter);
}

void to_json(json& j, const CaptureResource& v) {
  j = json{{"id", v.id},
           {"state", state_name(v.state)},
           {"created_at", v.created_at},
           {"updated_at", v.updated_at},
           {"params", v.params},
           {"photo", v.photo},
           {"timings_ms", v.timings},
           {"attempts", v.attempts},
           {"content_sha256", v.content_sha256},
           {"links", v.links}};
  put(j, "started_at", v.started_at);
  put(j, "finished_at", v.finished_at);
  put(j, "model", v.model);
  put(j, "model_trained", v.model_trained);
  put(j, "error", v.error);
}

void from_json(const json& j, CaptureResource& v) {
  v = CaptureResource{};
  get(j, "id", v.id);
  std::string state;
  get(j, "state", state);
  v.state = parse_state(state).value_or(CaptureState::kQueued);
  get(j, "created_at", v.created_at);
  get(j, "updated_at", v.updated_at);
  get(j, "started_at", v.started_at);
  get(j, "finished_at", v.finished_at);
  get(j, "params", v.params);
  get(j, "photo", v.photo);
  get(j, "timings_ms", v.timings);
  get(j, "attempts", v.attempts);
  get(j, "content_sha256", v.content_sha256);
  get(j, "model", v.model);
  get(j, "model_trained", v.model_trained);
  get(j, "error", v.error);
  get(j, "links", v.links);
}

void to_json(json& j, const CaptureList& v) {
  j = json{{"items", v.items}};
  put(j, "next_cursor", v.next_cursor);
}

void from_json(const json& j, CaptureList& v) {
  v = CaptureList{};
  get(j, "items", v.items);
  get(j, "next_cursor", v.next_cursor);
}

void to_json(json& j, const Readiness& v) {
  j = json{{"ready", v.ready},
           {"model_loaded", v.model_loaded},
           {"model_trained", v.model_trained},
           {"model", v.model},
           {"db_writable", v.db_writable},
           {"accepting", v.accepting},
           {"queue_depth", v.queue_depth},
           {"queue_capacity", v.queue_capacity},
           {"running", v.running},
           {"workers", v.workers}};
}

void from_json(const json& j, Readiness& v) {
  v = Readiness{};
  get(j, "ready", v.ready);
  get(j, "model_loaded", v.model_loaded);
  get(j, "model_trained", v.model_trained);
  get(j, "model", v.model);
  get(j, "db_writable", v.db_writable);
  get(j, "accepting", v.accepting);
  get(j, "queue_depth", v.queue_depth);
  get(j, "queue_capacity", v.queue_capacity);
  get(j, "running", v.running);
  get(j, "workers", v.workers);
}

}  // namespace flashmat::proto
