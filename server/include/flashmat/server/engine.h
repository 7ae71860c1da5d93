// The capture engine: what turns a validated photo into stored outputs. The service talks to it
// through this interface only, so the HTTP layer, the store and the workers never see torch;
// the real engine (server/torch/torch_engine.cpp, over flashmat::Predictor and flashmat::render)
// and the fake engines for tests (fake_engine.h) both implement it.
//
// Thread safety: every method may be called from many threads at once.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "flashmat/capture/capture.h"  // photo_options, summarize
#include "flashmat/capture/previews.h"
#include "flashmat/photo/photo.h"
#include "flashmat/proto/api.h"
#include "flashmat/server/output.h"

namespace flashmat::server {

// Names of the outputs an engine produces for a capture (the store's `outputs.name`).
std::string map_output(const std::string& map);          // "normal.png", ...
std::string preview_output(const std::string& preview);  // "render-flash.png", ...
constexpr const char* kInputOutput = "input.png";
constexpr const char* kSvbrdfOutput = "svbrdf.bin";  // internal: maps for re-rendering

// An output with its strong ETag (a prefix of the SHA-256 of the bytes).
Output make_output(const std::string& name, const std::string& content_type,
                   std::vector<uint8_t> bytes);

// Thrown by `run` when asked to stop (the server is draining): the capture goes back to queued.
class Cancelled : public std::exception {
 public:
  const char* what() const noexcept override { return "cancelled"; }
};

struct EngineStatus {
  std::string name;         // "torch", "fake", "fake-slow", "fake-fail"
  bool loaded = false;      // weights (or the fallback network) are ready
  bool trained = false;     // false: an untrained network or a fake
  std::string description;  // model name and source, for /readyz and capture resources
};

// The render scenes (the flash, the previews) are capture's (flashmat/capture/previews.h).
using capture::flash_render;
using capture::light_intensity;
using capture::preview_render;
using capture::RenderRequest;

struct EngineResult {
  std::vector<Output> outputs;  // every map, input.png, every preview, svbrdf.bin
  proto::StageTimings timings;  // prepare, inference, decode, refine, upsample, encode
  std::optional<proto::RefinementReport> refinement;  // when params.refine asked for it
};

class CaptureEngine {
 public:
  virtual ~CaptureEngine() = default;

  // Decodes and prepares the photo as `run` would, without the network: the upload is refused
  // synchronously when this throws flashmat::Error.
  virtual proto::PhotoSummary validate(const std::vector<uint8_t>& photo,
                                       const proto::CaptureParams& params) const = 0;
  // The whole capture. Throws flashmat::Error for bad input, Cancelled when `cancel` became
  // true between stages, anything else for internal failures.
  virtual EngineResult run(const std::vector<uint8_t>& photo, const proto::CaptureParams& params,
                           const std::atomic<bool>& cancel) const = 0;
  // PNG of the stored SVBRDF (svbrdf.bin) under a point light, tone-mapped to sRGB.
  virtual std::vector<uint8_t> render(const std::vector<uint8_t>& svbrdf,
                                      const RenderRequest& request) const = 0;
  virtual EngineStatus status() const = 0;
};

// What an engine's validate() does before a 202: the full prepare_photo checks (header,
// pixel limit, a decode that reads every byte, so truncation and corruption are caught),
// with libjpeg's reduced decode since the pixels are thrown away (~4x faster on 12 MP).
proto::PhotoSummary check_photo(const std::vector<uint8_t>& photo,
                                const proto::CaptureParams& params, int64_t max_pixels);

}  // namespace flashmat::server
