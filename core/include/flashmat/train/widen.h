// Widening a trained U-Net (network.h) into a wider one that computes the same function, so a
// wider model can be trained from the shipped weights instead of from scratch ("Net2WiderNet",
// Chen, Goodfellow and Shlens 2016).
//
// Every channel of the wide network copies one channel of the narrow one: the first channels
// copy themselves, the extra ones copy channels drawn at random. A copied channel computes the
// same values as its original (same incoming weights; instance norm and the global means then
// agree too), and every layer that reads it splits the original's outgoing weight between the
// copies, so the sums are unchanged. The split is random (fractions in [1/3, 2/3] of the
// pairs' share, summing to 1) rather than even: equal copies with equal outgoing weights would
// receive equal gradients and never become different channels.
//
// The same way a network without coordinate channels (network.h NetworkConfig::coordinates)
// grows them: the first layer's weights on the two new input channels start at zero, so the
// function is unchanged and training then learns what the positions are worth.
//
// Contract: `wide` must have the same config as `narrow` except a width at least as large and
// coordinates where `narrow` has none (else Error(kInvalidArgument)); its parameters are
// overwritten in place, on `wide`'s device and dtype. Deterministic for a seed. Not
// thread-safe with other users of either network.
#pragma once

#include <cstdint>

#include "flashmat/model/network.h"

namespace flashmat {

void widen_network(const UNetImpl& narrow, UNetImpl& wide, uint64_t seed);

// True when `from` can be widened into `to` (same everything but a width at least as large
// and coordinates that only `to` has).
bool can_widen(const NetworkConfig& from, const NetworkConfig& to);

}  // namespace flashmat
