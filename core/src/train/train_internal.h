// Pieces of the training loop (train.cpp) implemented in train_support.cpp: checkpoints, the
// fixed validation set. Private to the nn module.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "flashmat/maps/svbrdf.h"
#include "flashmat/model/network.h"
#include "flashmat/synth/synth.h"
#include "flashmat/train/loss.h"

namespace flashmat {

struct Checkpoint {
  int64_t step = 0;
  double elapsed_seconds = 0;
  std::string network_json;
  at::Tensor data_rng, loss_rng, dropout_rng;               // generator states
  std::shared_ptr<torch::serialize::InputArchive> archive;  // model and optimizer, when read
};

// Atomic (temporary file + rename); throws Error(kIoError).
void write_checkpoint(const std::string& path, const Checkpoint& cp, torch::nn::Module& model,
                      torch::optim::Optimizer& optimizer);
// Throws Error(kBadWeights) for a file that is not a checkpoint of ours.
Checkpoint read_checkpoint(const std::string& path);
// Loads the model and optimizer state of a checkpoint from read_checkpoint.
void apply_checkpoint(const Checkpoint& cp, torch::nn::Module& model,
                      torch::optim::Optimizer& optimizer, const at::Device& device);

// A fixed procedural set with fixed loss configurations, on the CPU.
struct ValidationSet {
  at::Tensor photos;  // [N,3,S,S]
  Svbrdf maps;
  std::vector<LossScene> scenes;  // [N,3] each
  int64_t size() const { return photos.defined() ? photos.size(0) : 0; }
};
ValidationSet make_validation_set(const SynthConfig& config, int64_t samples, uint64_t seed);
// Mean rendering loss of the network (eval mode, no dropout) over the set.
double validation_loss(UNetImpl& net, const ValidationSet& set, bool bf16,
                       const at::Device& device);

}  // namespace flashmat
