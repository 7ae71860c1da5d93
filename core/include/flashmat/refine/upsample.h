// High-resolution maps: the network's maps at its own resolution, brought to the photo's by
// upsampling guided by the photo itself.
//
// The network was trained on 256 px photos of the training field of view; run on a larger
// photo of the same field of view it sees every feature larger than it ever did, and under
// novel lights its maps are worse than its 256 px maps upsampled (docs/refinement.md). So
// the global structure comes from the network at 256 px, and the finer detail from the
// photo: bicubic upsampling of every map, then the diffuse multiplied by the photo's own
// detail above the network's band (photo over its low-passed self; the band starts where
// the network's maps are already blurred, measured per photo), because away from
// the highlight a flash photo is albedo times a shading that varies slowly. That detail is
//   - lightly denoised (a Gaussian of detail_sigma output pixels) and taken at
//     detail_strength, because a phone's sharpening, JPEG and noise all add fine contrast
//     that the albedo does not have;
//   - weighted by the diffuse's share of each pixel's radiance under the flash (under the
//     highlight the photo's detail is the specular's, not the albedo's) and left out where
//     the photo is clipped.
// Normals, roughness and specular are bicubic only: under a co-located flash the photo says
// little about fine relief outside the highlight.
//
// Thread safety: pure functions; concurrent calls are safe.
// Errors: Error(kInvalidArgument) for shapes that do not fit (below).
#pragma once

#include <ATen/ATen.h>

#include "flashmat/maps/svbrdf.h"

namespace flashmat {

// The side the network sees: larger captures are made at this side and upsampled.
constexpr int64_t kNetworkResolution = 256;

struct UpsampleOptions {
  // The network's maps are blurrier than its input: the photo's detail replaces theirs below
  // that blur too. It is measured on each photo (the Gaussian, in network pixels, under which
  // the photo correlates best with the network's diffuse), within these bounds.
  double min_network_blur = 0.7, max_network_blur = 4.0;
  double detail_sigma = 0.7;     // output pixels
  double detail_strength = 0.5;  // above the network's resolution: 0 none, 1 all of it
  double clip_level = 0.9;       // photo values at or above this carry no detail
};

// Maps [1,*,h,w] (what the network made from `photo` reduced to h x w) at the photo's
// resolution [1,3,H,W] (linear, H/h = W/w >= 1, an integer). Returns `maps` unchanged when
// the sizes are equal.
Svbrdf upsample_maps(const Svbrdf& maps, const at::Tensor& photo,
                     const UpsampleOptions& options = {});

// Bicubic upsampling of every map to H x W (normals renormalised, the rest clamped to [0,1]):
// the baseline that upsample_maps is measured against.
Svbrdf upsample_bicubic(const Svbrdf& maps, int64_t height, int64_t width);

// The photo [B,3,H,W] reduced by an integer factor to h x w (area average): what the network
// sees of a high-resolution photo.
at::Tensor reduce_photo(const at::Tensor& photo, int64_t height, int64_t width);

}  // namespace flashmat
