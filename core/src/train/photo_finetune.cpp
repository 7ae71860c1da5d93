#include "flashmat/train/photo_finetune.h"

#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/model/inference.h"
#include "flashmat/refine/refine.h"
#include "flashmat/render/render.h"

namespace flashmat {
namespace {

constexpr double kLogEpsilon = 0.01;

// Masked log-space L1 of the render, exposed as the photo (refine.h photo_exposure), to the
// photo.
at::Tensor photo_error(const at::Tensor& photo, const at::Tensor& render, const at::Tensor& mask) {
  const at::Tensor exposed = render.clamp_min(0) * photo_exposure(photo, render, mask);
  const at::Tensor d = ((exposed + kLogEpsilon).log() - (photo + kLogEpsilon).log()).abs() * mask;
  return d.sum() / (3 * mask.sum() + 1e-6);
}

Svbrdf predict_maps(UNet& net, const at::Tensor& photo, bool bf16) {
  ScopedCpuAutocast autocast(bf16);
  return net->predict(photo).to(at::kFloat);
}

}  // namespace

Svbrdf finetune_on_photos(UNet& net, const at::Tensor& photos, const FinetuneOptions& o,
                          std::vector<FinetuneReport>* reports) {
  std::vector<at::Tensor> saved;
  for (const auto& p : net->parameters()) saved.push_back(p.detach().clone());
  auto restore = [&] {
    at::NoGradGuard no_grad;
    const auto params = net->parameters();
    for (size_t i = 0; i < params.size(); ++i) {
      params[i].copy_(saved[i]);
      params[i].mutable_grad() = at::Tensor();  // no gradients left on the caller's network
    }
  };
  if (photos.size(0) == 0)
    throw Error(ErrorCode::kInvalidArgument, "finetune_on_photos: no photos");
  net->eval();
  std::vector<Svbrdf> out;
  try {
    for (int64_t b = 0; b < photos.size(0); ++b) {
      const at::Tensor photo = photos.narrow(0, b, 1).to(at::kFloat);
      const FlashGeometry geometry = flash_geometry_of(photo);
      const at::Tensor mask = (photo.amax(1, true) < o.clip_level).to(at::kFloat);
      at::Tensor start;
      {
        at::NoGradGuard no_grad;
        start = to_unit_interval(predict_maps(net, photo, o.bf16)).detach();
      }
      torch::optim::Adam adam(net->parameters(),
                              torch::optim::AdamOptions(o.learning_rate).betas({0.5, 0.999}));
      FinetuneReport report;
      torch::AutoGradMode with_gradients(true);  // callers such as evaluate() turn them off
      for (int step = 0; step < o.steps; ++step) {
        adam.zero_grad();
        const Svbrdf maps = predict_maps(net, photo, o.bf16);
        const at::Tensor fit = photo_error(photo, render_flash(maps, geometry), mask);
        const at::Tensor prior = (to_unit_interval(maps) - start).abs().mean();
        (fit + o.prior_weight * prior).backward();
        adam.step();
        if (step == 0) report.photo_error_before = fit.item<double>();
      }
      {
        at::NoGradGuard no_grad;
        out.push_back(predict_symmetrised(net, photo, o.symmetries, o.bf16));
        report.photo_error_after =
            photo_error(photo, render_flash(out.back().to(at::kFloat), geometry), mask)
                .item<double>();
      }
      if (reports) reports->push_back(report);
      restore();
    }
  } catch (...) {
    restore();
    throw;
  }
  return cat(out);
}

}  // namespace flashmat
