// Quarter turns and mirror images of maps and photos; see dihedral.h.
#include "flashmat/maps/dihedral.h"

#include <tuple>

#include "flashmat/base/error.h"

namespace flashmat {

at::Tensor apply_dihedral_image(const at::Tensor& images, int code) {
  if (code < 0 || code > 7) throw Error(ErrorCode::kInvalidArgument, "dihedral code not in 0-7");
  at::Tensor t = images;
  if (code & 4) {
    if (t.size(2) != t.size(3)) {
      throw Error(ErrorCode::kInvalidArgument, "apply_dihedral: transposes need square maps");
    }
    t = t.transpose(2, 3);
  }
  if (code & 1) t = t.flip({3});
  if (code & 2) t = t.flip({2});
  return t;
}

int inverse_dihedral(int code) {
  if (code < 0 || code > 7) throw Error(ErrorCode::kInvalidArgument, "dihedral code not in 0-7");
  return code == 5 ? 6 : code == 6 ? 5 : code;
}

Svbrdf apply_dihedral(const Svbrdf& maps, const std::vector<int>& codes) {
  if (int64_t(codes.size()) != maps.batch()) {
    throw Error(ErrorCode::kInvalidArgument, "apply_dihedral: one code per sample needed");
  }
  std::vector<Svbrdf> parts;
  for (int64_t b = 0; b < maps.batch(); ++b) {
    const int code = codes[b];
    const bool transpose = code & 4, flip_x = code & 1, flip_y = code & 2;
    auto image = [&](const at::Tensor& t) { return apply_dihedral_image(t, code); };
    Svbrdf one = maps.slice(b, 1);
    at::Tensor n = image(one.normal);
    at::Tensor nx = n.narrow(1, 0, 1), ny = n.narrow(1, 1, 1), nz = n.narrow(1, 2, 1);
    // Pixel (row, col) -> (col, row) maps plane (x, y) to (-y, -x); flips negate one axis.
    if (transpose) std::tie(nx, ny) = std::make_tuple(-ny, -nx);
    if (flip_x) nx = -nx;
    if (flip_y) ny = -ny;
    parts.push_back(
        {at::cat({nx, ny, nz}, 1), image(one.diffuse), image(one.roughness), image(one.specular)});
  }
  Svbrdf out = cat(parts);
  return {out.normal.contiguous(), out.diffuse.contiguous(), out.roughness.contiguous(),
          out.specular.contiguous()};
}

}  // namespace flashmat
