// The capture API's contract in C++: resources, request parameters, problem details and the
// paths of every route, with JSON (de)serialisation. The server and the client both build on
// these types and nothing else, so they cannot drift apart; proto/openapi.yaml is the same
// contract for other clients, and a test keeps the two in step.
//
// Thread safety: plain values and pure functions; safe to use from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace flashmat::proto {

// ---- Captures ----------------------------------------------------------------------------

enum class CaptureState { kQueued, kRunning, kDone, kFailed };

const char* state_name(CaptureState state);  // "queued", "running", "done", "failed"
std::optional<CaptureState> parse_state(const std::string& name);

// Options of one capture, from query parameters or multipart fields (see parse_capture_params).
struct CaptureParams {
  std::optional<double> fov_degrees;        // camera field of view across the longer side
  std::optional<double> focal_length_35mm;  // 35 mm-equivalent focal length, overrides EXIF
  bool linear = false;                      // the photo holds linear values (no sRGB decode)
  int resolution = 256;                     // side of the output maps
  // Forward passes averaged over turned/mirrored photos (1, 2, 4 or 8); absent: the server's
  // setting (flashmat-server --symmetries, 2 unless set). More passes, better maps, more time.
  std::optional<int> symmetries;
  // A label for people (the web app sends the file name): 1-200 bytes of UTF-8 without
  // control characters. Not part of the content digest: the same photo under another name
  // is the same capture.
  std::optional<std::string> name;
  // Maps made to wrap around without a seam (core relief.h make_tileable), for materials
  // repeated over a surface; the blend softens a band along the edges.
  bool tileable = false;
  // Capture-time refinement (core refine.h; experimental, docs/refinement.md): how many
  // renders of the capture scene it may spend testing a glossy dielectric (grey specular 0.04,
  // one finish roughness) against a network read that looks like the network's failure on
  // such materials (a metal with a dark hole under the highlight). 0, the default, is off;
  // otherwise kMinRefineRenders to kMaxRefineRenders (base refine_budget.h). Part of the
  // content digest when not 0.
  int refine = 0;

  bool operator==(const CaptureParams& other) const;
};


constexpr int kResolutionStep = 256;  // the network halves the input 8 times
constexpr int kDefaultMaxResolution = 2048;  // maps above 256 px are upsampled (upsample.h)
constexpr size_t kMaxCaptureNameBytes = 200;

// A capture name made from any text (a file name): invalid UTF-8 and control characters
// become '?', cut to kMaxCaptureNameBytes at a character boundary; nullopt when empty.
std::optional<std::string> capture_name_from(const std::string& text);

// Parameter names a capture accepts; anything else is refused so a typo cannot go unnoticed.
const std::vector<std::string>& capture_param_names();

// Validates and converts string fields. Throws flashmat::Error(kInvalidArgument) naming the
// offending parameter: unknown name, repeated name, unparsable or out-of-range value,
// fov_degrees together with focal_length_35mm, resolution not a multiple of kResolutionStep or
// above max_resolution, symmetries other than 1, 2, 4, 8, refine other than 0 or
// kMinRefineRenders..kMaxRefineRenders.
CaptureParams parse_capture_params(const std::vector<std::pair<std::string, std::string>>& fields,
                                   int max_resolution = kDefaultMaxResolution);

// The same parameters as query fields (for the client); inverse of parse_capture_params.
std::vector<std::pair<std::string, std::string>> capture_param_fields(const CaptureParams& params);

// What the server learned about the uploaded photo while validating it.
struct PhotoSummary {
  std::string format;         // "jpeg" or "png"
  int width = 0, height = 0;  // after EXIF orientation
  int exif_orientation = 1;
  double fov_degrees = 0;     // field of view used for the crop
  std::string fov_source;     // "exif", "focal-length", "fov", "default"
  int crop_side = 0;          // side of the square crop, in photo pixels
  bool crop_clamped = false;  // the camera was narrower than the training field of view
  int64_t bytes = 0;          // size of the upload
  std::string content_type;   // as uploaded
};

// What the capture-time refinement did (CaptureParams::refine; core refine.h RefineReport).
struct RefinementReport {
  int budget = 0;    // the refine parameter it ran with
  int renders = 0;   // hypotheses it rendered (0: the network's read was not questioned)
  bool questioned = false;  // the network's read looked like its glossy-dielectric failure
  bool dielectric = false;  // a uniform dielectric finish replaced the network's lobe
  // When questioned: the best dielectric finish's roughness, kept or not, and how uneven the
  // diffuse each explanation implies is around the highlight (lower: flatter; the flatter one
  // is kept).
  std::optional<double> finish_roughness;
  std::optional<double> network_score, dielectric_score;
  std::array<double, 3> exposure{1, 1, 1};    // photo over the kept maps' render, per channel
  double photo_error_before = 0;  // log-space L1 to the photo, unclipped pixels, network maps
  double photo_error_after = 0;   // the same for the stored maps
  double clipped_share = 0;       // share of the photo's pixels left out as clipped
  double network_specular = 0;    // the network's mean specular luminance
  double network_hole = 1;        // the network's diffuse, centre over ring around the highlight
  double milliseconds = 0;

  bool operator==(const RefinementReport& other) const;
};

// Milliseconds per stage; absent stages have not run.
using StageTimings = std::map<std::string, double>;
// Stage names: "queued" (accepted -> started), "prepare", "inference", "decode", "refine",
// "upsample", "encode" (PNGs and preview renders), "total" (started -> outputs ready to store).

// RFC 9457 problem details.
struct Problem {
  std::string type;   // stable URI, problem_type(slug)
  std::string title;  // short, fixed per type
  int status = 500;
  std::string detail;    // this occurrence, safe to show a user
  std::string instance;  // request path
  std::string request_id;
  std::optional<std::string> parameter;  // offending parameter, when there is one
};

// Unix milliseconds as the API writes times: RFC 3339 UTC with milliseconds,
// "2026-12-17T12:00:00.000Z".
std::string format_time(int64_t unix_ms);

struct CaptureResource {
  std::string id;
  CaptureState state = CaptureState::kQueued;
  std::string created_at;  // RFC 3339 UTC with milliseconds
  std::string updated_at;
  std::optional<std::string> started_at;
  std::optional<std::string> finished_at;
  CaptureParams params;
  PhotoSummary photo;
  StageTimings timings;
  int attempts = 0;                          // times a worker started it (> 1 after a crash)
  std::string content_sha256;                // of photo bytes and canonical parameters
  std::optional<std::string> model;          // description of the model that made the maps
  std::optional<bool> model_trained;         // false: an untrained network made them
  std::optional<RefinementReport> refinement;  // when params.refine asked for it and it ran
  std::optional<Problem> error;              // when failed
  std::map<std::string, std::string> links;  // "self", "normal", ..., "zip", "render", ...
};

struct CaptureList {
  std::vector<CaptureResource> items;      // newest first
  std::optional<std::string> next_cursor;  // absent on the last page
};

constexpr int kDefaultListLimit = 20;
constexpr int kMaxListLimit = 100;

// ---- Health ------------------------------------------------------------------------------

struct Readiness {
  bool ready = false;
  bool model_loaded = false;
  bool model_trained = false;
  std::string model;
  bool db_writable = false;
  bool accepting = false;   // false while draining
  int64_t queue_depth = 0;  // queued, not yet started
  int64_t queue_capacity = 0;
  int64_t running = 0;
  int workers = 0;
};

// ---- Names and paths ---------------------------------------------------------------------

// The four maps, in the order the network produces them.
const std::vector<std::string>& map_names();      // normal, diffuse, roughness, specular
// Maps derived from the stored normals on request (core relief.h): height (16-bit grey, its
// range in plane units in a tEXt chunk), ao (ambient occlusion, 8-bit grey).
const std::vector<std::string>& derived_map_names();
// flash, raking, top, and tiled (2 x 2 copies under the flash, at twice the maps' size)
const std::vector<std::string>& preview_names();
// glb (one glTF binary), mtlx, unreal, unity, blender (zips of PNG sets; core export.h)
const std::vector<std::string>& export_formats();
// PNG depth of an export (`bits`): 8 (the default) or 16 for the PNG sets; glb is 8-bit.
// "8" or "16" -> 8 or 16; anything else (or 16 with glb) throws flashmat::Error
// (kInvalidArgument) naming `bits`.
constexpr int kDefaultExportBits = 8;
int parse_export_bits(const std::string& text, const std::string& format);
// The file name an export is saved under: ID.glb, or ID-FORMAT.zip for the PNG sets
// (ID-FORMAT-16bit.zip at 16 bits).
std::string export_file_name(const std::string& id, const std::string& format,
                             int bits = kDefaultExportBits);

// ---- capture.json ------------------------------------------------------------------------
// The description saved beside a capture's files, by the server in maps.zip, by `flashmat
// download/upload/batch -o` and by the offline `flashmat capture`, all through this one
// writer: the capture resource's fields (as the API returns them), what each file holds
// ("maps"), the BRDF ("brdf"), the plane convention ("plane") and, when known, the range of
// height.png in plane units ("height_range_plane_units": [min, max]).
nlohmann::json capture_json(const CaptureResource& capture,
                            const std::optional<std::array<double, 2>>& height_range);
// The range a height.png records in its tEXt chunk "flashmat:height-range" ("min max"), or
// nullopt when it has none.
std::optional<std::array<double, 2>> height_range_of_png(const std::string& png);

constexpr const char* kApiPrefix = "/v1";
std::string captures_path();                                                  // /v1/captures
std::string capture_path(const std::string& id);                              // /v1/captures/{id}
std::string map_path(const std::string& id, const std::string& map);          // .../maps/{map}.png
std::string input_path(const std::string& id);                                // .../input.png
std::string zip_path(const std::string& id);                                  // .../maps.zip
std::string render_path(const std::string& id);                               // .../render.png
std::string export_path(const std::string& id, const std::string& format,     // .../export?format=
                        int bits = kDefaultExportBits);                       //    [&bits=16]
std::string preview_path(const std::string& id, const std::string& preview);  // .../renders/x.png
std::string openapi_path();    // /v1/openapi.yaml
std::string health_path();     // /healthz: the process answers
std::string readiness_path();  // /readyz: it can take captures (Readiness)
std::string metrics_path();    // /metrics: Prometheus text
std::map<std::string, std::string> capture_links(const std::string& id, CaptureState state);

// A capture id: "cap_" then 26 lowercase base32 characters. Anything else is not an id.
bool valid_capture_id(const std::string& id);

// ---- Problem types -----------------------------------------------------------------------

// "urn:flashmat:problem:<slug>"; slugs are listed in openapi.yaml and never change meaning.
std::string problem_type(const std::string& slug);
// The slug of a problem type, or "" when it is not one of ours.
std::string problem_slug(const std::string& type);
// A client's text as it may appear in a problem's detail: printable ASCII only (the detail
// must be valid UTF-8 JSON), at most 64 characters then "..." (a 5 kB value is not echoed).
std::string printable(const std::string& text);

// The OpenAPI document, embedded from proto/openapi.yaml at build time.
const std::string& openapi_yaml();

// ---- JSON --------------------------------------------------------------------------------
// Absent optionals are omitted; unknown fields are ignored when reading (forward compatible).

void to_json(nlohmann::json& j, const CaptureParams& v);
void from_json(const nlohmann::json& j, CaptureParams& v);
void to_json(nlohmann::json& j, const RefinementReport& v);
void from_json(const nlohmann::json& j, RefinementReport& v);
void to_json(nlohmann::json& j, const PhotoSummary& v);
void from_json(const nlohmann::json& j, PhotoSummary& v);
void to_json(nlohmann::json& j, const Problem& v);
void from_json(const nlohmann::json& j, Problem& v);
void to_json(nlohmann::json& j, const CaptureResource& v);
void from_json(const nlohmann::json& j, CaptureResource& v);
void to_json(nlohmann::json& j, const CaptureList& v);
void from_json(const nlohmann::json& j, CaptureList& v);
void to_json(nlohmann::json& j, const Readiness& v);
void from_json(const nlohmann::json& j, Readiness& v);

// Deterministic text of the parameters (sorted keys, defaults included): part of the content
// hash that deduplicates identical uploads.
std::string canonical_params(const CaptureParams& params);

// CaptureResource::content_sha256: SHA-256 (hex) of the photo bytes, "\n" and
// canonical_params(params). The server deduplicates on it and the batch client keys its
// manifest by it, so both call this one function (defined in digest.cpp).
std::string content_sha256(const std::vector<uint8_t>& photo, const CaptureParams& params);

}  // namespace flashmat::proto
