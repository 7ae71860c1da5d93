// The real engine: flashmat::Predictor for the maps, flashmat::render for previews and
// re-renders; the outputs assembled as every engine's (engine/map_planes.h capture_outputs).
// The only server file that includes torch.
#include "flashmat/server/torch_engine.h"

#include <chrono>
#include <cstring>

#include "engine/map_planes.h"
#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/model/inference.h"
#include "flashmat/render/render.h"

namespace flashmat::server {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

Svbrdf svbrdf_from_planes(const MapPlanes& planes) {
  at::Tensor packed =
      at::from_blob(const_cast<float*>(planes.data.data()),
                    {1, MapPlanes::kChannels, planes.height, planes.width}, at::kFloat)
          .clone();
  return from_unit_interval(packed);
}

MapPlanes planes_from_svbrdf(const Svbrdf& maps) {
  at::Tensor packed = to_unit_interval(maps.to(at::kFloat)).to(at::kCPU).contiguous();
  MapPlanes planes(static_cast<int>(packed.size(3)), static_cast<int>(packed.size(2)));
  std::memcpy(planes.data.data(), packed.data_ptr<float>(), planes.data.size() * sizeof(float));
  return planes;
}

// Linear radiance [1,3,H,W] -> sRGB PNG, clipped like an ideal camera.
std::vector<uint8_t> radiance_png(const at::Tensor& radiance) {
  PngOptions o;
  o.srgb = true;
  return encode_png(radiance[0].clamp(0, 1), o);
}

at::Tensor render_request(const Svbrdf& maps, const RenderRequest& r) {
  auto opts = maps.diffuse.options();
  double intensity = light_intensity(r);
  Light light;
  light.emitter.kind = Emitter::Kind::kPoint;
  light.emitter.where = at::tensor({r.light[0], r.light[1], r.light[2]}, opts).view({1, 3});
  light.intensity = at::full({1, 1}, intensity, opts);
  Camera camera;
  camera.kind = Emitter::Kind::kPoint;
  camera.where = at::tensor({r.view[0], r.view[1], r.view[2]}, opts).view({1, 3});
  return render(maps, light, camera);
}

class TorchEngine : public CaptureEngine {
 public:
  explicit TorchEngine(const TorchEngineOptions& o) : o_(o) {
    at::set_num_threads(std::max(1, o.threads));
    PredictorOptions p;
    p.model_path = o.model_path;
    p.allow_untrained = o.allow_untrained;
    p.threads = std::max(1, o.threads);
    p.bf16 = o.bf16;
    p.symmetries = o.symmetries;
    p.device = o.device;
    predictor_ = Predictor::load(p);
  }

  proto::PhotoSummary validate(const std::vector<uint8_t>& photo,
                               const proto::CaptureParams& params) const override {
    if (params.resolution % predictor_->input_stride() != 0)
      throw Error(ErrorCode::kInvalidArgument, "parameter 'resolution' must be a multiple of " +
                                                   std::to_string(predictor_->input_stride()) +
                                                   " for this model");
    return check_photo(photo, params, o_.max_pixels);
  }

  EngineResult run(const std::vector<uint8_t>& photo, const proto::CaptureParams& params,
                   const std::atomic<bool>& cancel) const override {
    if (cancel.load()) throw Cancelled();
    at::NoGradGuard no_grad;
    Prediction pr = predictor_->predict_photo(photo, capture::photo_options(params, o_.max_pixels),
                                              params.symmetries.value_or(0), params.refine);
    EngineResult result;
    result.timings["prepare"] = pr.timings.prepare_ms;
    result.timings["inference"] = pr.timings.inference_ms;
    result.timings["decode"] = pr.timings.decode_ms;
    if (pr.refinement) {
      result.timings["refine"] = pr.timings.refine_ms;
      result.refinement = capture::summarize(*pr.refinement, params.refine);
    }
    if (pr.timings.upsample_ms > 0) result.timings["upsample"] = pr.timings.upsample_ms;

    // Past the forward pass the rest takes milliseconds: finish rather than cancel.
    auto t0 = Clock::now();
    MapPlanes planes = planes_from_svbrdf(pr.maps.to(at::kFloat));
    if (params.tileable) make_planes_tileable(planes);
    PngOptions srgb;
    srgb.srgb = true;
    Svbrdf stored;  // the stored maps as tensors, converted once for their previews
    result.outputs = capture_outputs(
        planes, encode_png(pr.input[0].to(at::kFloat).clamp(0, 1), srgb),
        [&](const MapPlanes& m, bool is_stored, const RenderRequest& scene) {
          if (!is_stored) return radiance_png(render_request(svbrdf_from_planes(m), scene));
          if (!stored.diffuse.defined()) stored = svbrdf_from_planes(m);
          return radiance_png(render_request(stored, scene));
        });
    result.timings["encode"] = ms_since(t0);
    return result;
  }

  std::vector<uint8_t> render(const std::vector<uint8_t>& svbrdf,
                              const RenderRequest& request) const override {
    at::NoGradGuard no_grad;
    Svbrdf maps = svbrdf_from_planes(decode_svbrdf_blob(svbrdf));
    return radiance_png(render_request(maps, request));
  }

  EngineStatus status() const override {
    return {"torch", true, predictor_->trained(), predictor_->description()};
  }

 private:
  TorchEngineOptions o_;
  std::unique_ptr<Predictor> predictor_;
};

}  // namespace

std::unique_ptr<CaptureEngine> make_torch_engine(const TorchEngineOptions& options) {
  return std::make_unique<TorchEngine>(options);
}

}  // namespace flashmat::server
