// JSON forms of the API types. Absent optionals are omitted; readers ignore unknown fields and
// take defaults for missing ones, so either side can add fields without breaking the other.
//
// Each type lists its fields once (Fields<T>::each); to_json and from_json both walk that list,
// so the two directions cannot disagree about a key or forget a field.
#include "flashmat/proto/api.h"

namespace flashmat::proto {
namespace {

using nlohmann::json;

template <typename T>
void put(json& j, const char* key, const T& v) {
  j[key] = v;
}

template <typename T>
void put(json& j, const char* key, const std::optional<T>& v) {
  if (v) j[key] = *v;
}

void put(json& j, const char* key, CaptureState v) { j[key] = state_name(v); }

// A missing or null field keeps the default; a field of the wrong type throws json's type_error.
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

// An unknown state name reads as queued (a newer server's state, shown as not finished yet).
void get(const json& j, const char* key, CaptureState& out) {
  std::string name;
  get(j, key, name);
  out = parse_state(name).value_or(CaptureState::kQueued);
}

// Fields<T>::each(v, f) calls f(key, member) for every field of T, in reading order; v is
// const when writing.
template <typename T>
struct Fields;

template <typename T>
void write_fields(json& j, const T& v) {
  j = json::object();
  Fields<T>::each(v, [&](const char* key, const auto& member) { put(j, key, member); });
}

template <typename T>
void read_fields(const json& j, T& v) {
  v = T{};
  Fields<T>::each(v, [&](const char* key, auto& member) { get(j, key, member); });
}

template <>
struct Fields<CaptureParams> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("fov_degrees", v.fov_degrees);
    f("focal_length_35mm", v.focal_length_35mm);
    f("linear", v.linear);
    f("resolution", v.resolution);
    f("symmetries", v.symmetries);
    f("name", v.name);
    f("tileable", v.tileable);
    f("refine", v.refine);
  }
};

template <>
struct Fields<RefinementReport> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("budget", v.budget);
    f("renders", v.renders);
    f("questioned", v.questioned);
    f("dielectric", v.dielectric);
    f("finish_roughness", v.finish_roughness);
    f("network_score", v.network_score);
    f("dielectric_score", v.dielectric_score);
    f("exposure", v.exposure);
    f("photo_error_before", v.photo_error_before);
    f("photo_error_after", v.photo_error_after);
    f("clipped_share", v.clipped_share);
    f("network_specular", v.network_specular);
    f("network_hole", v.network_hole);
    f("milliseconds", v.milliseconds);
  }
};

template <>
struct Fields<PhotoSummary> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("format", v.format);
    f("width", v.width);
    f("height", v.height);
    f("exif_orientation", v.exif_orientation);
    f("fov_degrees", v.fov_degrees);
    f("fov_source", v.fov_source);
    f("crop_side", v.crop_side);
    f("crop_clamped", v.crop_clamped);
    f("bytes", v.bytes);
    f("content_type", v.content_type);
  }
};

template <>
struct Fields<Problem> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("type", v.type);
    f("title", v.title);
    f("status", v.status);
    f("detail", v.detail);
    f("instance", v.instance);
    f("request_id", v.request_id);
    f("parameter", v.parameter);
  }
};

template <>
struct Fields<CaptureResource> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("id", v.id);
    f("state", v.state);
    f("created_at", v.created_at);
    f("updated_at", v.updated_at);
    f("started_at", v.started_at);
    f("finished_at", v.finished_at);
    f("params", v.params);
    f("photo", v.photo);
    f("timings_ms", v.timings);
    f("attempts", v.attempts);
    f("content_sha256", v.content_sha256);
    f("model", v.model);
    f("model_trained", v.model_trained);
    f("refinement", v.refinement);
    f("error", v.error);
    f("links", v.links);
  }
};

template <>
struct Fields<CaptureList> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("items", v.items);
    f("next_cursor", v.next_cursor);
  }
};

template <>
struct Fields<Readiness> {
  template <typename V, typename F>
  static void each(V& v, F&& f) {
    f("ready", v.ready);
    f("model_loaded", v.model_loaded);
    f("model_trained", v.model_trained);
    f("model", v.model);
    f("db_writable", v.db_writable);
    f("accepting", v.accepting);
    f("queue_depth", v.queue_depth);
    f("queue_capacity", v.queue_capacity);
    f("running", v.running);
    f("workers", v.workers);
  }
};

}  // namespace

void to_json(json& j, const CaptureParams& v) { write_fields(j, v); }
void from_json(const json& j, CaptureParams& v) { read_fields(j, v); }
void to_json(json& j, const RefinementReport& v) { write_fields(j, v); }
void from_json(const json& j, RefinementReport& v) { read_fields(j, v); }
void to_json(json& j, const PhotoSummary& v) { write_fields(j, v); }
void from_json(const json& j, PhotoSummary& v) { read_fields(j, v); }
void from_json(const json& j, Problem& v) { read_fields(j, v); }
void to_json(json& j, const CaptureResource& v) { write_fields(j, v); }
void from_json(const json& j, CaptureResource& v) { read_fields(j, v); }
void to_json(json& j, const CaptureList& v) { write_fields(j, v); }
void from_json(const json& j, CaptureList& v) { read_fields(j, v); }
void to_json(json& j, const Readiness& v) { write_fields(j, v); }
void from_json(const json& j, Readiness& v) { read_fields(j, v); }

void to_json(json& j, const Problem& v) {
  write_fields(j, v);
  // The request path and id are left out, not sent empty, when a problem has none.
  if (v.instance.empty()) j.erase("instance");
  if (v.request_id.empty()) j.erase("request_id");
}

}  // namespace flashmat::proto
