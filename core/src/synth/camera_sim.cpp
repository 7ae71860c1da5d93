// The phone-photo simulation of synth.h: flash rendering plus camera effects.
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/render/render.h"
#include "flashmat/synth/noise.h"
#include "flashmat/synth/synth.h"

namespace flashmat {
namespace {

at::Tensor uniform(int64_t n, double lo, double hi, at::Generator& gen) {
  return at::rand({n}, gen, at::kFloat) * (hi - lo) + lo;
}

// Log-uniform in [max / 10^decades, max].
at::Tensor log_uniform(int64_t n, double max, double decades, at::Generator& gen) {
  return at::pow(10.0, uniform(n, -decades, 0.0, gen)) * max;
}

// JPEG round trip of 8-bit RGB codes [3,H,W] (uint8, CPU).
at::Tensor jpeg_round_trip(const at::Tensor& codes, int quality) {
  const int h = int(codes.size(1)), w = int(codes.size(2));
  at::Tensor hwc = codes.permute({1, 2, 0}).contiguous();
  cv::Mat rgb(h, w, CV_8UC3, hwc.data_ptr<uint8_t>()), bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> bytes;
  if (!cv::imencode(".jpg", bgr, bytes, {cv::IMWRITE_JPEG_QUALITY, quality})) {
    throw Error(ErrorCode::kIoError, "JPEG encoding of a synthetic photo failed");
  }
  cv::Mat decoded = cv::imdecode(bytes, cv::IMREAD_COLOR);
  if (decoded.empty() || decoded.rows != h || decoded.cols != w) {
    throw Error(ErrorCode::kIoError, "JPEG decoding of a synthetic photo failed");
  }
  cv::cvtColor(decoded, rgb, cv::COLOR_BGR2RGB);
  return at::from_blob(rgb.data, {h, w, 3}, at::kByte).permute({2, 0, 1}).clone();
}

// Quantisation by table lookup, indexed by sqrt(x): the square root spreads the dark end much
// as the sRGB curve does, so kSteps entries land within ~0.03 of a code of exact rounding, at
// a fraction of the cost of evaluating the curve per pixel.
constexpr int64_t kSteps = 16384;

// 8-bit sRGB code of each table entry.
const at::Tensor& srgb_code_table() {
  static const at::Tensor table = [] {
    at::Tensor s = at::arange(kSteps, at::kFloat) / double(kSteps - 1);
    return (linear_to_srgb(s * s) * 255.0).round().to(at::kByte);
  }();
  return table;
}

// Linear value of each 8-bit sRGB code.
const at::Tensor& srgb_decode_table() {
  static const at::Tensor table = srgb_to_linear(at::arange(256, at::kFloat) / 255.0);
  return table;
}

// Linear value after 8-bit quantisation, for each table entry.
const at::Tensor& quantised_table() {
  static const at::Tensor table =
      srgb_decode_table().index_select(0, srgb_code_table().to(at::kLong));
  return table;
}

// What metering aims at: the mean photo of a mid-grey (0.18) matte plane under the flash.
double metering_reference() {
  static const double mean =
      render_flash(constant_svbrdf(1, 64, 64, 0.18, 0.6, 0.04)).mean().item<double>();
  return mean;
}

// Version 7's metering: the gain (per photo, [B] CPU float) that pulls the photo's recorded
// mean (clipped at 1, as a phone meters its own frames) towards the reference by `strength`
// in log space, bounded to [1/max_gain, max_gain]. A boost applies only to photos recording
// darker than the reference, to the strength and to the upper bound in stops alike
// (max_gain^boost).
at::Tensor meter_recorded_mean(const at::Tensor& x, const at::Tensor& strength,
                               const at::Tensor& boost, double max_gain) {
  const int64_t B = x.size(0);
  auto recorded = [&](const at::Tensor& log_gain) {
    at::Tensor g = log_gain.exp().to(x.options()).view({B, 1, 1, 1});
    return (x * g).clamp(0.0, 1.0).mean({1, 2, 3}).to(at::kCPU, at::kFloat).clamp_min(1e-4);
  };
  const at::Tensor unmetered = recorded(at::zeros({B}, at::kFloat));
  const at::Tensor ratio = metering_reference() / unmetered;
  const at::Tensor applied =
      boost.defined() ? at::where(ratio > 1, boost, at::ones_like(boost)) : at::ones({B});
  const at::Tensor a = strength * applied;
  const at::Tensor target = unmetered * at::pow(ratio, a);
  // The recorded mean grows with the gain, so bisection in log gain finds it (or a bound).
  at::Tensor lo = at::full({B}, -std::log(max_gain), at::kFloat);
  at::Tensor hi = applied * std::log(max_gain);
  for (int i = 0; i < 16; ++i) {
    at::Tensor mid = 0.5 * (lo + hi);
    at::Tensor below = recorded(mid) < target;
    lo = at::where(below, mid, lo);
    hi = at::where(below, hi, mid);
  }
  return at::where(a > 0, (0.5 * (lo + hi)).exp(), at::ones_like(a));
}

}  // namespace

at::Tensor simulate_flash_photo(const Svbrdf& maps, const CameraEffects& fx, at::Generator& gen,
                                const at::Tensor& metering_boost) {
  at::NoGradGuard no_grad;
  const int64_t B = maps.batch(), H = maps.height(), W = maps.width();
  const at::TensorOptions options = maps.diffuse.options();

  // All draws first, in a fixed order, whatever the options enable.
  at::Tensor radius = uniform(B, 0, 1, gen).sqrt() * fx.max_flash_offset;
  at::Tensor angle = uniform(B, 0, 2 * M_PI, gen);
  at::Tensor exposure = at::pow(2.0, uniform(B, -fx.exposure_stops, fx.exposure_stops, gen));
  at::Tensor log_wb = at::randn({B, 3}, gen, at::kFloat) * fx.white_balance;
  at::Tensor shot = log_uniform(B, fx.shot_noise_max, 2.0, gen);
  at::Tensor read = log_uniform(B, fx.read_noise_max, 1.5, gen);
  at::Tensor jpeg_u = uniform(B, 0, 1, gen);
  at::Tensor quality = uniform(B, fx.jpeg_quality_min, fx.jpeg_quality_max + 1, gen)
                           .floor()
                           .clamp_max(fx.jpeg_quality_max);
  at::Tensor noise = at::randn({B, 3, H, W}, gen, at::kFloat).to(options);
  at::Tensor metering = uniform(B, 0, fx.auto_exposure, gen);
  at::Tensor boost;
  if (metering_boost.defined()) {
    if (metering_boost.dim() != 1 || metering_boost.size(0) != B)
      throw Error(ErrorCode::kInvalidArgument, "simulate_flash_photo: metering_boost must be [B]");
    boost = metering_boost.to(at::kCPU, at::kFloat);
  }
  at::Tensor rolloff_u = uniform(B, 0, 1, gen);
  at::Tensor knee = uniform(B, 0.4, 0.9, gen);
  at::Tensor sharpen_u = uniform(B, 0, 1, gen);
  at::Tensor sharpen_amount = uniform(B, 0.3, 1.2, gen);
  // Drawn only where enabled, so that older versions' streams stay as they were.
  at::Tensor falloff =
      fx.flash_falloff_max > 0 ? uniform(B, 0, fx.flash_falloff_max, gen) : at::Tensor();
  at::Tensor scene_wb = fx.scene_white_balance_max > 0
                            ? uniform(B, 0, fx.scene_white_balance_max, gen)
                            : at::Tensor();

  FlashGeometry geometry;
  at::Tensor where = at::stack({radius * at::cos(angle), radius * at::sin(angle),
                                at::full({B}, geometry.camera_distance(), at::kFloat)},
                               1);
  Light flash{{Emitter::Kind::kPoint, where.to(options)},
              at::full({B, 1}, geometry.flash_intensity(), options)};
  at::Tensor x = render(maps, flash, geometry.camera(B, options));
  if (falloff.defined()) {
    // cos(theta) of each pixel centre's ray, the plane being 2 units wide at the camera's
    // distance; cos^k = exp(k log cos).
    const double d = geometry.camera_distance();
    at::Tensor log_cos =
        -0.5 * (1.0 + noise::plane_coords(H, W, options).square().sum(1, true) / (d * d)).log();
    x = x * (falloff.to(options).view({B, 1, 1, 1}) * log_cos).exp();
  }

  // Metering pulls each photo's mean towards a mid-grey plane's by its strength; the gain is
  // bounded as a phone's exposure range is.
  at::Tensor metered;
  if (fx.meter_recorded) {
    metered = meter_recorded_mean(x, metering, boost, fx.max_metering_gain);
  } else {  // versions 6 and before: the unclipped mean, the boost on every boosted photo
    if (boost.defined()) metering = metering * boost;
    at::Tensor mean = x.mean({1, 2, 3}).to(at::kCPU, at::kFloat).clamp_min(1e-4);
    metered = at::pow(metering_reference() / mean, metering)
                  .clamp(1.0 / fx.max_metering_gain, fx.max_metering_gain);
  }
  if (scene_wb.defined()) {
    // Grey world: the phone divides out the mean colour it sees (the flash highlight's white
    // included), to the photo's own strength and within its range of colour temperatures.
    at::Tensor log_mean = x.mean({2, 3}).to(at::kCPU, at::kFloat).clamp_min(1e-6).log();
    at::Tensor pull = (log_mean - log_mean.mean(1, true)) * scene_wb.view({B, 1});
    log_wb = log_wb - pull.clamp(-kSceneWhiteBalanceMaxLog, kSceneWhiteBalanceMaxLog);
  }
  // White balance keeps the mean log gain at zero so it does not act as exposure.
  at::Tensor gains = at::exp(log_wb - log_wb.mean(1, true)) * (exposure * metered).view({B, 1});
  x = x * gains.view({B, 3, 1, 1}).to(options);
  at::Tensor variance = x.clamp_min(0.0) * shot.view({B, 1, 1, 1}).to(options) +
                        read.square().view({B, 1, 1, 1}).to(options);
  x = (x + variance.sqrt() * noise).clamp_min(0.0);
  // Highlight roll-off (where drawn; elsewhere the knee is 1, a plain clip).
  at::Tensor k = at::where(rolloff_u < fx.highlight_rolloff_probability, knee, at::ones_like(knee))
                     .view({B, 1, 1, 1})
                     .to(options);
  at::Tensor span = (1.0 - k).clamp_min(1e-6);
  at::Tensor shoulder = 1.0 - span * at::exp(-(x - k) / span);
  x = at::where(x > k, shoulder, x).clamp(0.0, 1.0);
  // Sharpening works on display values (square root, close to sRGB), as a phone's does.
  at::Tensor amount =
      at::where(sharpen_u < fx.sharpen_probability, sharpen_amount, at::zeros_like(sharpen_amount));
  if (amount.gt(0).any().item<bool>()) {
    at::Tensor display = x.sqrt();
    at::Tensor taps = at::tensor({1.f, 2.f, 1.f}, at::kFloat).to(options) / 4.0;
    at::Tensor kernel = (taps.view({3, 1}) * taps.view({1, 3})).expand({3, 1, 3, 3}).contiguous();
    at::Tensor blurred = at::conv2d(at::replication_pad2d(display, {1, 1, 1, 1}), kernel,
                                    c10::nullopt, at::IntArrayRef{1}, at::IntArrayRef{0},
                                    at::IntArrayRef{1}, 3);
    display = display + amount.view({B, 1, 1, 1}).to(options) * (display - blurred);
    x = display.clamp(0.0, 1.0).square();
  }
  if (!fx.quantize) return x;

  at::Tensor index = (x.sqrt_() * double(kSteps - 1) + 0.5).to(at::kLong).flatten();
  const at::Device device = options.device();
  at::Tensor photo = quantised_table().to(device).index_select(0, index).view({B, 3, H, W});
  auto ju = jpeg_u.accessor<float, 1>();
  auto jq = quality.accessor<float, 1>();
  const int64_t per_sample = 3 * H * W;
  for (int64_t b = 0; b < B; ++b) {
    if (ju[b] >= fx.jpeg_probability) continue;
    at::Tensor mine = index.narrow(0, b * per_sample, per_sample).cpu();
    at::Tensor codes = srgb_code_table().index_select(0, mine).view({3, H, W});
    at::Tensor decoded = jpeg_round_trip(codes, int(jq[b])).flatten().to(at::kLong);
    photo[b].copy_(srgb_decode_table().index_select(0, decoded).view({3, H, W}).to(device));
  }
  return photo;
}

}  // namespace flashmat
