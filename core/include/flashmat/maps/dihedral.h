// The eight symmetries of the square (quarter turns and mirror images) applied to SVBRDF maps
// and to photos. Under the capture flash, which sits at the photo's centre, a turned photo is
// a photo of the turned material: training augments with them and inference averages over
// them. Pure functions on tensors; they throw Error(kInvalidArgument) for a code outside 0-7,
// a code count that does not match the batch, or a transpose of non-square maps.
#pragma once

#include <ATen/ATen.h>

#include <vector>

#include "flashmat/maps/svbrdf.h"

namespace flashmat {

// Random 90-degree rotations and flips [B] (codes 0-7) applied to maps, with the normals'
// tangent components transformed to match (rendering commutes with the transform).
Svbrdf apply_dihedral(const Svbrdf& maps, const std::vector<int>& codes);
// The same transform of plain images [B,C,H,W] (photos): pixels only. Code bits: 4 transpose,
// then 1 mirror x, then 2 mirror y.
at::Tensor apply_dihedral_image(const at::Tensor& images, int code);
// The code that undoes `code` (a transpose followed by one mirror is a quarter turn, undone by
// the other quarter turn; every other code undoes itself).
int inverse_dihedral(int code);

}  // namespace flashmat
