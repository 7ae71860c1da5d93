// Procedural materials for training data: one generator per material class of the paper
// (paint, plastic, leather, metal, wood, fabric, stone, tiles, ground), created by name from
// named, ranged parameters (Mitsuba style: each generator's file documents its parameters in a
// table at the top; docs/materials.md lists them all). Every `generate` call draws a fresh
// variant per sample, each parameter uniform in its range; that is the perturbation of the
// paper's key parameters. Values follow physically based guidelines: dielectric specular grey
// ~0.04, metals with bright specular and near-black diffuse, roughness mostly 0.3-0.8.
//
// Generators are immutable after construction: `generate` is const and safe to call from
// several threads at once, each with its own generator.
#pragma once

#include <ATen/ATen.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "flashmat/maps/svbrdf.h"

namespace flashmat {

struct ParameterRange {
  double lo = 0;
  double hi = 0;  // lo == hi fixes the parameter
};

struct ParameterSpec {
  std::string name;
  ParameterRange range;   // default sampling range
  ParameterRange limits;  // what the generator accepts (overrides must stay inside)
  std::string description;
};

using ParameterOverrides = std::map<std::string, ParameterRange>;

class MaterialGenerator {
 public:
  virtual ~MaterialGenerator() = default;

  const std::string& name() const { return name_; }
  int class_id() const { return class_id_; }
  // Parameters with the overrides applied.
  const std::vector<ParameterSpec>& parameters() const { return specs_; }
  const ParameterSpec& parameter(const std::string& name) const;

  // A batch of random variants [B,C,H,W], float, on `options`' device. Random numbers come
  // from `gen` (a CPU generator), so equal seeds give equal materials on any device.
  virtual Svbrdf generate(int64_t batch, int64_t height, int64_t width, at::Generator& gen,
                          const at::TensorOptions& options = at::kFloat) const = 0;

 protected:
  // Throws Error(kInvalidArgument) for an unknown parameter or a range outside its limits.
  MaterialGenerator(std::string name, std::vector<ParameterSpec> specs,
                    const ParameterOverrides& overrides);

 private:
  std::string name_;
  int class_id_;
  std::vector<ParameterSpec> specs_;
};

// The nine class names, in class-id order.
const std::vector<std::string>& material_class_names();
// Class id of a name; throws Error(kInvalidArgument) listing the valid names.
int material_class_id(const std::string& name);

// Registry: the generator for a class name. Throws Error(kInvalidArgument) for an unknown name,
// an unknown parameter, or a range outside the parameter's limits.
std::unique_ptr<MaterialGenerator> make_material_generator(
    const std::string& name, const ParameterOverrides& overrides = {});

// Convex mix of two materials: mask [B,1,H,W] in [0,1] is the weight of `b`. Albedos and
// roughness are alpha-blended; normals are blended and renormalised.
Svbrdf mix_materials(const Svbrdf& a, const Svbrdf& b, const at::Tensor& mask);

// A random soft mask [B,1,H,W] in [0,1] for mix_materials: thresholded fBm with a random
// coverage and edge softness per sample.
at::Tensor random_mix_mask(int64_t batch, int64_t height, int64_t width, at::Generator& gen,
                           const at::TensorOptions& options = at::kFloat);

}  // namespace flashmat
