// Generator base class, registry, mixing, and the private kit the class generators share.
#include "flashmat/synth/materials.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "flashmat/base/error.h"
#include "material_kit.h"

namespace flashmat {
namespace {

using Factory = std::unique_ptr<MaterialGenerator> (*)(const ParameterOverrides&);

struct ClassEntry {
  const char* name;
  Factory make;
};

const std::vector<ClassEntry>& class_table() {
  static const std::vector<ClassEntry> table = {
      {"paint", kit::make_paint}, {"plastic", kit::make_plastic}, {"leather", kit::make_leather},
      {"metal", kit::make_metal}, {"wood", kit::make_wood},       {"fabric", kit::make_fabric},
      {"stone", kit::make_stone}, {"tiles", kit::make_tiles},     {"ground", kit::make_ground},
  };
  return table;
}

std::string joined_names() {
  std::string out;
  for (const auto& n : material_class_names()) out += (out.empty() ? "" : ", ") + n;
  return out;
}

at::Tensor uniform_cpu(int64_t batch, double lo, double hi, at::Generator& gen) {
  return at::rand({batch, 1, 1, 1}, gen, at::kFloat) * (hi - lo) + lo;
}

}  // namespace

const std::vector<std::string>& material_class_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& e : class_table()) out.emplace_back(e.name);
    return out;
  }();
  return names;
}

int material_class_id(const std::string& name) {
  const auto& names = material_class_names();
  auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) {
    throw Error(ErrorCode::kInvalidArgument,
                "unknown material class '" + name + "' (known: " + joined_names() + ")");
  }
  return int(it - names.begin());
}

std::unique_ptr<MaterialGenerator> make_material_generator(const std::string& name,
                                                           const ParameterOverrides& overrides) {
  return class_table()[material_class_id(name)].make(overrides);
}

MaterialGenerator::MaterialGenerator(std::string name, std::vector<ParameterSpec> specs,
                                     const ParameterOverrides& overrides)
    : name_(std::move(name)), class_id_(material_class_id(name_)), specs_(std::move(specs)) {
  for (const auto& [key, range] : overrides) {
    auto it = std::find_if(specs_.begin(), specs_.end(),
                           [&](const ParameterSpec& s) { return s.name == key; });
    if (it == specs_.end()) {
      std::string known;
      for (const auto& s : specs_) known += (known.empty() ? "" : ", ") + s.name;
      throw Error(ErrorCode::kInvalidArgument,
                  name_ + ": unknown parameter '" + key + "' (known: " + known + ")");
    }
    if (!(range.lo <= range.hi) || range.lo < it->limits.lo || range.hi > it->limits.hi) {
      std::ostringstream msg;
      msg << name_ << ": range [" << range.lo << ", " << range.hi << "] for '" << key
          << "' is empty or outside its limits [" << it->limits.lo << ", " << it->limits.hi << "]";
      throw Error(ErrorCode::kInvalidArgument, msg.str());
    }
    it->range = range;
  }
}

const ParameterSpec& MaterialGenerator::parameter(const std::string& name) const {
  for (const auto& s : specs_) {
    if (s.name == name) return s;
  }
  throw Error(ErrorCode::kInvalidArgument, name_ + ": no parameter '" + name + "'");
}

Svbrdf mix_materials(const Svbrdf& a, const Svbrdf& b, const at::Tensor& mask) {
  Svbrdf out;
  at::Tensor n = at::lerp(a.normal, b.normal, mask);
  out.normal = n * n.square().sum(1, true).clamp_min(1e-12).rsqrt();
  out.diffuse = at::lerp(a.diffuse, b.diffuse, mask);
  out.roughness = at::lerp(a.roughness, b.roughness, mask);
  out.specular = at::lerp(a.specular, b.specular, mask);
  return out;
}

at::Tensor random_mix_mask(int64_t batch, int64_t height, int64_t width, at::Generator& gen,
                           const at::TensorOptions& options) {
  const double cells = 2.0 + 4.0 * at::rand({1}, gen, at::kDouble).item<double>();
  at::Tensor f = noise::fbm({batch, 1, height, width, options}, {cells, 5, 0.5}, gen);
  // Threshold sets the coverage (~20-80 %), width the softness of the transition.
  at::Tensor t = uniform_cpu(batch, -0.85, 0.85, gen).to(options);
  at::Tensor w = at::exp(uniform_cpu(batch, std::log(0.03), std::log(0.6), gen)).to(options);
  return kit::smoothstep(t - w, t + w, f);
}

namespace kit {

Context::Context(const MaterialGenerator& material, int64_t batch, int64_t height, int64_t width,
                 at::Generator& gen, const at::TensorOptions& options)
    : material_(material),
      batch_(batch),
      height_(height),
      width_(width),
      gen_(gen),
      options_(options.dtype(at::kFloat)) {}

at::Tensor Context::param(const std::string& name) const {
  const ParameterRange& r = material_.parameter(name).range;
  return uniform(r.lo, r.hi);
}

double Context::scalar(const std::string& name) const {
  const ParameterRange& r = material_.parameter(name).range;
  return uniform_scalar(r.lo, r.hi);
}

int64_t Context::integer(const std::string& name) const {
  const ParameterRange& r = material_.parameter(name).range;
  const int64_t lo = std::llround(r.lo), hi = std::llround(r.hi);
  return std::min(hi, lo + int64_t(uniform_scalar(0, 1) * double(hi - lo + 1)));
}

// Always draws, even for fixed ranges, so overriding one parameter leaves the others' draws
// unchanged.
at::Tensor Context::uniform(double lo, double hi) const {
  return uniform_cpu(batch_, lo, hi, gen_).to(options_);
}

double Context::uniform_scalar(double lo, double hi) const {
  return lo + (hi - lo) * at::rand({1}, gen_, at::kDouble).item<double>();
}

at::Tensor Context::chance(const at::Tensor& p) const { return (uniform(0, 1) < p).to(at::kFloat); }

at::Tensor Context::chance(double p) const { return (uniform(0, 1) < p).to(at::kFloat); }

at::Tensor Context::fbm(const noise::FbmOptions& options, int64_t channels) const {
  return noise::fbm({batch_, channels, height_, width_, options_}, options, gen_);
}

at::Tensor Context::frame(const at::Tensor& scale, double max_angle) const {
  at::Tensor angle = uniform(-max_angle, max_angle).view({-1});
  at::Tensor offset = at::rand({batch_, 2}, gen_, at::kFloat).to(options_) * 2.0 - 1.0;
  return noise::transform_coords(noise::plane_coords(height_, width_, options_),
                                 scale.reshape({-1}), angle, offset * scale.reshape({-1, 1}));
}

Context Context::with_batch(int64_t batch) const {
  return Context(material_, batch, height_, width_, gen_, options_);
}

Svbrdf by_variant(const Context& ctx, const std::vector<double>& weights,
                  const std::function<Svbrdf(int, const Context&)>& make) {
  double total = 0;
  for (double w : weights) total += w;
  at::Tensor u = at::rand({ctx.batch()}, ctx.gen(), at::kDouble);
  auto acc = u.accessor<double, 1>();
  std::vector<std::vector<int64_t>> groups(weights.size());
  for (int64_t b = 0; b < ctx.batch(); ++b) {
    double c = 0;
    size_t v = 0;
    for (; v + 1 < weights.size(); ++v) {
      c += weights[v] / total;
      if (acc[b] < c) break;
    }
    groups[v].push_back(b);
  }
  std::vector<Svbrdf> parts;
  std::vector<int64_t> position(ctx.batch());
  int64_t next = 0;
  for (size_t v = 0; v < groups.size(); ++v) {
    if (groups[v].empty()) continue;
    parts.push_back(make(int(v), ctx.with_batch(int64_t(groups[v].size()))));
    for (int64_t b : groups[v]) position[b] = next++;
  }
  if (parts.size() == 1) return parts[0];
  Svbrdf all = cat(parts);
  at::Tensor index = at::tensor(position, at::kLong).to(ctx.options().device());
  return {all.normal.index_select(0, index), all.diffuse.index_select(0, index),
          all.roughness.index_select(0, index), all.specular.index_select(0, index)};
}

at::Tensor color(const at::Tensor& hue, const at::Tensor& saturation, const at::Tensor& luminance) {
  // [B] -> [B,1,1,1]; 4-d inputs (per-pixel values, e.g. per tile) are used as they are.
  auto as4d = [](const at::Tensor& t) { return t.dim() == 4 ? t : t.reshape({-1, 1, 1, 1}); };
  at::Tensor h = (hue - at::floor(hue));
  h = as4d(h) * 6.0;
  at::Tensor pure =
      at::cat({((h - 3.0).abs() - 1.0), (2.0 - (h - 2.0).abs()), (2.0 - (h - 4.0).abs())}, 1)
          .clamp(0.0, 1.0);
  // HSV is a display-space model: blend towards white there, then linearise.
  at::Tensor display = 1.0 + as4d(saturation) * (pure - 1.0);
  at::Tensor lin = display.pow(2.2);
  at::Tensor lum =
      (lin.narrow(1, 0, 1) * 0.2126 + lin.narrow(1, 1, 1) * 0.7152 + lin.narrow(1, 2, 1) * 0.0722);
  return (lin * (as4d(luminance) / lum)).clamp(0.0, 0.95);
}

at::Tensor color_param(const Context& ctx, const std::string& prefix) {
  at::Tensor h = ctx.param(prefix + "hue"), s = ctx.param(prefix + "saturation");
  return color(h, s, ctx.param(prefix + "albedo"));
}

at::Tensor smoothstep(double e0, double e1, const at::Tensor& x) {
  at::Tensor t = ((x - e0) * (1.0 / (e1 - e0))).clamp(0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

at::Tensor smoothstep(const at::Tensor& e0, const at::Tensor& e1, const at::Tensor& x) {
  at::Tensor t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

at::Tensor vary(const at::Tensor& color, const at::Tensor& field, const at::Tensor& amount) {
  return color * at::exp(field * amount);
}

at::Tensor vary(const at::Tensor& color, const at::Tensor& field, double amount) {
  return color * at::exp(field * amount);
}

Svbrdf assemble(const Context& ctx, const at::Tensor& height, const at::Tensor& diffuse,
                const at::Tensor& roughness, const at::Tensor& specular) {
  const int64_t B = ctx.batch(), H = ctx.height(), W = ctx.width();
  // Every class scales its whole relief by its `relief_scale`, drawn per sample: the class's
  // shapes stay, their tilts are matched to artist-made materials (docs/materials.md).
  const at::Tensor relief = ctx.param("relief_scale").reshape({-1});
  Svbrdf out;
  out.normal =
      height.defined()
          ? noise::height_to_normal(height.expand({B, 1, H, W}), relief)
          : at::cat({at::zeros({B, 2, H, W}, ctx.options()), at::ones({B, 1, H, W}, ctx.options())},
                    1);
  out.diffuse = diffuse.clamp(0.0, 1.0).expand({B, 3, H, W}).contiguous();
  out.roughness = roughness.clamp(0.02, 1.0).expand({B, 1, H, W}).contiguous();
  out.specular = specular.clamp(0.0, 1.0).expand({B, 3, H, W}).contiguous();
  return out;
}

Svbrdf ProceduralMaterial::generate(int64_t batch, int64_t height, int64_t width,
                                    at::Generator& gen, const at::TensorOptions& options) const {
  if (batch < 1 || height < 8 || width < 8) {
    throw Error(ErrorCode::kInvalidArgument, name() + ": batch must be >= 1 and maps >= 8x8");
  }
  return body_(Context(*this, batch, height, width, gen, options));
}

}  // namespace kit
}  // namespace flashmat
