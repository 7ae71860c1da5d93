// Function-preserving widening of the U-Net; see widen.h. Works on the parameters by name
// (network.h lists them) so it needs nothing private of the network.
#include "flashmat/train/widen.h"

#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"

namespace flashmat {
namespace {

// Which narrow channel each wide channel copies: itself for the first `narrow` channels, one
// drawn at random for the others.
at::Tensor channel_sources(int64_t narrow, int64_t wide, at::Generator& gen) {
  auto index = at::arange(wide, at::kLong);
  if (wide > narrow) {
    index.slice(0, narrow).copy_(at::randint(narrow, {wide - narrow}, gen, at::kLong));
  }
  return index;
}

// A map for a concatenation of two inputs: the second's sources shifted past the first's.
at::Tensor concat_sources(const at::Tensor& first, int64_t first_narrow,
                          const at::Tensor& second) {
  return at::cat({first, second + first_narrow});
}

// `w` expanded along its input dimension `dim` by `sources`, each original weight split
// between its copies in random shares that sum to exactly the original.
at::Tensor split_inputs(const at::Tensor& w, int64_t dim, const at::Tensor& sources,
                        at::Generator& gen) {
  auto expanded = w.index_select(dim, sources);
  if (sources.size(0) == w.size(dim)) return expanded;
  auto shares = at::empty(expanded.sizes(), w.options()).uniform_(1.0, 2.0, gen);
  auto totals = at::zeros(w.sizes(), w.options()).index_add_(dim, sources, shares);
  return expanded * shares / totals.index_select(dim, sources);
}

class Widener {
 public:
  Widener(const UNetImpl& narrow, UNetImpl& wide, uint64_t seed)
      : narrow_(narrow.named_parameters()),
        wide_(wide.named_parameters()),
        gen_(at::make_generator<at::CPUGeneratorImpl>(seed)),
        depth_(narrow.config().depth),
        narrow_first_inputs_(narrow.config().first_layer_inputs()),
        wide_first_inputs_(wide.config().first_layer_inputs()),
        c_(narrow.layer_channels()),
        C_(wide.layer_channels()) {}

  void run() {
    torch::NoGradGuard no_grad;
    const int count = static_cast<int>(c_.size());
    // Channel sources of every layer's output (x), of a decoder layer's first conv (mid) and
    // of the global vector entering layer i (g[i], dimension channels[i]).
    std::vector<at::Tensor> x(count), mid(count), g(count);
    for (int i = 0; i < count; ++i) {
      x[i] = channel_sources(c_[i], C_[i], gen_);
      mid[i] = channel_sources(c_[i], C_[i], gen_);
      g[i] = channel_sources(c_[i], C_[i], gen_);
    }
    const auto identity_in = at::arange(narrow_tensor("global_in.weight").size(1), at::kLong);
    // enc1 reads the photo's channels and, when the narrow network has them, its coordinates.
    const auto first_in = at::arange(narrow_first_inputs_, at::kLong);

    set("global_in.weight", split_inputs(rows("global_in.weight", g[1]), 1, identity_in, gen_));
    set("global_in.bias", rows("global_in.bias", g[1]));
    for (int i = 0; i < count; ++i) {
      const bool decoder = i >= depth_;
      const std::string name = decoder ? "dec" + std::to_string(i - depth_ + 1)
                                       : "enc" + std::to_string(i + 1);
      at::Tensor in = i == 0 ? first_in : x[i - 1];
      if (decoder && i > depth_) in = concat_sources(x[i - 1], c_[i - 1], x[2 * depth_ - 1 - i]);
      if (decoder) {
        conv(name + ".conv.weight", mid[i], in);
        conv(name + ".conv2.weight", x[i], mid[i]);
      } else if (i == 0 && wide_first_inputs_ > narrow_first_inputs_) {
        // The coordinate channels the narrow network did not have start with zero weights.
        const at::Tensor w = split_inputs(rows(name + ".conv.weight", x[i]), 1, in, gen_);
        auto shape = w.sizes().vec();
        shape[1] = wide_first_inputs_ - narrow_first_inputs_;
        set(name + ".conv.weight", at::cat({w, at::zeros(shape, w.options())}, 1));
      } else {
        conv(name + ".conv.weight", x[i], in);
      }
      if (has(name + ".norm_scale")) {
        set(name + ".norm_scale", rows(name + ".norm_scale", x[i]));
        set(name + ".norm_offset", rows(name + ".norm_offset", x[i]));
      }
      if (has(name + ".inject.weight")) {
        set(name + ".inject.weight",
            split_inputs(rows(name + ".inject.weight", x[i]), 1, g[i], gen_));
      }
      if (has(name + ".global_fc.weight")) {
        const auto inputs = concat_sources(g[i], c_[i], x[i]);
        set(name + ".global_fc.weight",
            split_inputs(rows(name + ".global_fc.weight", g[i + 1]), 1, inputs, gen_));
        set(name + ".global_fc.bias", rows(name + ".global_fc.bias", g[i + 1]));
      }
    }
    set("output_prior", narrow_tensor("output_prior"));
    for (const auto& item : wide_) {
      if (!written_.count(item.key())) {
        throw std::logic_error("widen_network: parameter " + item.key() + " not set");
      }
    }
  }

 private:
  bool has(const std::string& name) const { return narrow_.find(name) != nullptr; }

  at::Tensor narrow_tensor(const std::string& name) const {
    const at::Tensor* t = narrow_.find(name);
    if (t == nullptr) throw std::logic_error("widen_network: no parameter " + name);
    // In the networks' own precision: a double network widens to double rounding.
    return t->detach().to(at::kCPU);
  }

  at::Tensor rows(const std::string& name, const at::Tensor& sources) const {
    return narrow_tensor(name).index_select(0, sources);
  }

  void conv(const std::string& name, const at::Tensor& out, const at::Tensor& in) {
    set(name, split_inputs(rows(name, out), 1, in, gen_));
  }

  void set(const std::string& name, const at::Tensor& value) {
    at::Tensor* target = wide_.find(name);
    if (target == nullptr || target->sizes() != value.sizes()) {
      throw std::logic_error("widen_network: shape mismatch for " + name);
    }
    target->copy_(value);
    written_.insert(name);
  }

  torch::OrderedDict<std::string, at::Tensor> narrow_, wide_;
  at::Generator gen_;
  int depth_;
  int64_t narrow_first_inputs_, wide_first_inputs_;
  std::vector<int64_t> c_, C_;
  std::set<std::string> written_;
};

}  // namespace

bool can_widen(const NetworkConfig& from, const NetworkConfig& to) {
  NetworkConfig same_width = from;
  same_width.width = to.width;
  same_width.coordinates = to.coordinates;
  return to.width >= from.width && (to.coordinates || !from.coordinates) &&
         network_config_to_json(same_width) == network_config_to_json(to);
}

void widen_network(const UNetImpl& narrow, UNetImpl& wide, uint64_t seed) {
  if (!can_widen(narrow.config(), wide.config())) {
    throw Error(ErrorCode::kInvalidArgument,
                "cannot widen " + network_config_to_json(narrow.config()) + " into " +
                    network_config_to_json(wide.config()) +
                    ": only a larger width (and added coordinates) may differ");
  }
  Widener(narrow, wide, seed).run();
}

}  // namespace flashmat
