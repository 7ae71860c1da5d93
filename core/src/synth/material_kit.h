// Private helpers shared by the material generators: per-call random draws, colours, and the
// final assembly of maps from a height field. Not part of the public API.
#pragma once

#include <ATen/ATen.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "flashmat/synth/materials.h"
#include "flashmat/synth/noise.h"

namespace flashmat::kit {

// Everything one generate() call needs: sizes, the generator, the target device, and the
// parameters. All random numbers are drawn on the CPU from `gen`, then moved to `options`.
class Context {
 public:
  Context(const MaterialGenerator& material, int64_t batch, int64_t height, int64_t width,
          at::Generator& gen, const at::TensorOptions& options);

  int64_t batch() const { return batch_; }
  int64_t height() const { return height_; }
  int64_t width() const { return width_; }
  at::Generator& gen() const { return gen_; }
  const at::TensorOptions& options() const { return options_; }
  const MaterialGenerator& material() const { return material_; }

  // [B,1,1,1] uniform in the named parameter's range.
  at::Tensor param(const std::string& name) const;
  // One value for the whole call, uniform in the named parameter's range.
  double scalar(const std::string& name) const;
  // One integer in [round(lo), round(hi)] of the named parameter.
  int64_t integer(const std::string& name) const;
  // [B,1,1,1] uniform in [lo, hi].
  at::Tensor uniform(double lo, double hi) const;
  // [B,1,1,1] float 1 with probability p, else 0.
  at::Tensor chance(const at::Tensor& p) const;
  at::Tensor chance(double p) const;
  double uniform_scalar(double lo, double hi) const;
  at::Tensor seeds() const { return noise::draw_seeds(batch_, gen_, options_); }

  // Standardised fBm [B,C,H,W] at the call's size.
  at::Tensor fbm(const noise::FbmOptions& options, int64_t channels = 1) const;
  // Plane coordinates scaled by `scale` ([B] or [B,1,1,1]), rotated by a random angle in
  // [-max_angle, max_angle] and shifted by up to `scale` in x and y per sample (a random crop
  // of an endless pattern): coordinates in pattern units.
  at::Tensor frame(const at::Tensor& scale, double max_angle) const;

  // A sub-context over `batch` samples (used to split a batch by variant).
  Context with_batch(int64_t batch) const;

 private:
  const MaterialGenerator& material_;
  int64_t batch_, height_, width_;
  at::Generator& gen_;
  at::TensorOptions options_;
};

// Draws one variant per sample (with the given relative weights), generates each group with
// `make(variant, sub_context)` and returns the maps in sample order.
Svbrdf by_variant(const Context& ctx, const std::vector<double>& weights,
                  const std::function<Svbrdf(int, const Context&)>& make);

// Linear RGB [B,3,1,1] from hue (turns), saturation in [0,1] and linear luminance, each [B].
at::Tensor color(const at::Tensor& hue, const at::Tensor& saturation, const at::Tensor& luminance);
// Linear RGB from named parameters "<prefix>hue", "<prefix>saturation", "<prefix>albedo".
at::Tensor color_param(const Context& ctx, const std::string& prefix);

at::Tensor smoothstep(double e0, double e1, const at::Tensor& x);
at::Tensor smoothstep(const at::Tensor& e0, const at::Tensor& e1, const at::Tensor& x);

// Multiplies a colour by exp(amount * field): brightness variation that stays positive.
at::Tensor vary(const at::Tensor& color, const at::Tensor& field, const at::Tensor& amount);
at::Tensor vary(const at::Tensor& color, const at::Tensor& field, double amount);

// Final maps from a height field (plane units) and albedos/roughness broadcastable to
// [B,C,H,W]; clamps to valid ranges and makes every map contiguous and full size.
Svbrdf assemble(const Context& ctx, const at::Tensor& height, const at::Tensor& diffuse,
                const at::Tensor& roughness, const at::Tensor& specular);

// One factory per class (each in its own file).
std::unique_ptr<MaterialGenerator> make_paint(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_plastic(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_leather(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_metal(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_wood(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_fabric(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_stone(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_tiles(const ParameterOverrides& overrides);
std::unique_ptr<MaterialGenerator> make_ground(const ParameterOverrides& overrides);

// The generator subclass each class file instantiates: name, specs and a generate function.
class ProceduralMaterial final : public MaterialGenerator {
 public:
  using Body = std::function<Svbrdf(const Context&)>;
  ProceduralMaterial(std::string name, std::vector<ParameterSpec> specs,
                     const ParameterOverrides& overrides, Body body)
      : MaterialGenerator(std::move(name), std::move(specs), overrides), body_(std::move(body)) {}

  Svbrdf generate(int64_t batch, int64_t height, int64_t width, at::Generator& gen,
                  const at::TensorOptions& options) const override;

 private:
  Body body_;
};

}  // namespace flashmat::kit
