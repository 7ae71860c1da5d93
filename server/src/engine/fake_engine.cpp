#include "flashmat/server/fake_engine.h"

#include <chrono>
#include <stdexcept>
#include <thread>

#include "engine/map_planes.h"

namespace flashmat::server {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

class FakeEngine : public CaptureEngine {
 public:
  explicit FakeEngine(FakeEngineOptions o) : o_(std::move(o)) {}

  proto::PhotoSummary validate(const std::vector<uint8_t>& photo,
                               const proto::CaptureParams& params) const override {
    return check_photo(photo, params, o_.max_pixels);
  }

  EngineResult run(const std::vector<uint8_t>& photo, const proto::CaptureParams& params,
                   const std::atomic<bool>& cancel) const override {
    EngineResult result;
    auto t0 = Clock::now();
    PreparedPhoto prepared = prepare_photo(photo, capture::photo_options(params, o_.max_pixels));
    result.timings["prepare"] = ms_since(t0);

    // The "network": wait, in small steps so a drain does not have to wait for it.
    auto t1 = Clock::now();
    auto until = t1 + std::chrono::milliseconds(o_.delay_ms);
    while (Clock::now() < until) {
      if (cancel.load()) throw Cancelled();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (cancel.load()) throw Cancelled();
    if (o_.name == "fake-fail")
      throw std::runtime_error("fake engine failure (internal detail: /secret/path)");
    result.timings["inference"] = ms_since(t1);

    auto t2 = Clock::now();
    const cv::Mat& img = prepared.linear;
    MapPlanes maps(img.cols, img.rows);
    for (int y = 0; y < img.rows; ++y) {
      const auto* row = img.ptr<cv::Vec3f>(y);
      for (int x = 0; x < img.cols; ++x) {
        size_t i = size_t(y) * img.cols + x;
        maps.plane(0)[i] = 0.5f;
        maps.plane(1)[i] = 0.5f;
        maps.plane(2)[i] = 1.0f;
        for (int c = 0; c < 3; ++c) {
          maps.plane(3 + c)[i] = row[x][c];
          maps.plane(7 + c)[i] = 0.04f;
        }
        maps.plane(6)[i] = 0.5f;
      }
    }
    if (params.tileable) make_planes_tileable(maps);
    result.timings["decode"] = ms_since(t2);

    auto t3 = Clock::now();
    result.outputs = capture_outputs(maps, encode_linear_rgb_png(img),
                                     [](const MapPlanes& m, bool, const RenderRequest& scene) {
                                       return encode_linear_rgb_png(render_lambert_planes(m, scene));
                                     });
    result.timings["encode"] = ms_since(t3);
    return result;
  }

  std::vector<uint8_t> render(const std::vector<uint8_t>& svbrdf,
                              const RenderRequest& request) const override {
    return encode_linear_rgb_png(render_lambert_planes(decode_svbrdf_blob(svbrdf), request));
  }

  EngineStatus status() const override {
    return {o_.name, true, false,
            o_.name + " engine: no network, maps derived from the photo (for tests)"};
  }

 private:
  FakeEngineOptions o_;
};

}  // namespace

std::unique_ptr<CaptureEngine> make_fake_engine(const FakeEngineOptions& options) {
  if (options.name != "fake" && options.name != "fake-slow" && options.name != "fake-fail")
    throw std::invalid_argument("unknown engine '" + options.name + "'");
  return std::make_unique<FakeEngine>(options);
}

}  // namespace flashmat::server
