// Fused CPU kernels for `render`: one pass over the texels instead of ~40 full-size
// temporaries, for the forward pass and for a hand-derived backward pass (gradients for the
// four maps; lights and cameras are treated as constants). They evaluate the same formulas as
// ggx.cpp; the RenderFused and gradient tests check the two paths agree.
#include "render_fused.h"

#include <ATen/Parallel.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace flashmat::detail {
namespace {

// Flat views of the inputs, broadcast over the batch, for one scalar type.
template <typename T>
struct Scene {
  at::Tensor n, d, r, s, lw, cw, li;  // keep the contiguous copies alive
  const T *np, *dp, *rp, *sp, *lwp, *cwp, *lip;
  int64_t batch, h, w, plane, li_channels;
  bool light_point, camera_point;

  Scene(const at::Tensor& normal, const at::Tensor& diffuse, const at::Tensor& roughness,
        const at::Tensor& specular, const at::Tensor& light_where, const at::Tensor& camera_where,
        const at::Tensor& intensity, bool light_is_point, bool camera_is_point) {
    n = normal.contiguous(), d = diffuse.contiguous(), r = roughness.contiguous();
    s = specular.contiguous();
    batch = d.size(0), h = d.size(2), w = d.size(3), plane = h * w;
    const auto type = d.scalar_type();
    lw = light_where.to(type).expand({batch, 3}).contiguous();
    cw = camera_where.to(type).expand({batch, 3}).contiguous();
    li = intensity.to(type).reshape({intensity.size(0), -1}).expand({batch, -1}).contiguous();
    li_channels = li.size(1);
    np = n.data_ptr<T>(), dp = d.data_ptr<T>(), rp = r.data_ptr<T>(), sp = s.data_ptr<T>();
    lwp = lw.data_ptr<T>(), cwp = cw.data_ptr<T>(), lip = li.data_ptr<T>();
    light_point = light_is_point, camera_point = camera_is_point;
  }
};

// Kernels are written for the compiler's vectoriser: a row of texels is one `omp simd` loop
// of straight-line code (selects, no calls but inlined ones; int texel index, since int64 ->
// float conversion does not vectorise before AVX-512DQ), built with the flags set for this
// file in core/CMakeLists.txt. The float entry points are compiled for AVX-512, AVX2 and
// baseline x86-64 and chosen at load time (target_clones): the project builds for baseline
// x86-64, and in scalar form these kernels took ~45 % of a training step.
// ThreadSanitizer builds take the baseline kernels only: target_clones' ifunc resolvers run
// during relocation, before TSan's runtime starts, and instrumented they crash at load.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define FLASHMAT_INLINE inline __attribute__((always_inline))
#define FLASHMAT_LAMBDA_INLINE __attribute__((always_inline))
#ifdef __SANITIZE_THREAD__
#define FLASHMAT_CLONES
#else
#define FLASHMAT_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#endif
#else
#define FLASHMAT_INLINE inline
#define FLASHMAT_LAMBDA_INLINE
#define FLASHMAT_CLONES
#endif

template <typename T>
FLASHMAT_INLINE T reciprocal_length(T x, T y, T z) {
  return T(1) / std::sqrt(std::max(x * x + y * y + z * z, T(1e-24)));
}

// 2^x for the Fresnel weight's exponent (x in [-12.6, 0]). float: round to the nearest integer
// n, 2^n from the exponent bits, 2^f (|f| <= 0.5) by a degree-6 series (relative error
// ~1.2e-7), so that the loop vectorises; double keeps the library function (tests).
FLASHMAT_INLINE double exp2_loop(double x) { return std::exp2(x); }
FLASHMAT_INLINE float exp2_loop(float x) {
  x = std::min(0.0f, std::max(-100.0f, x));
  const float rounded = (x + 12582912.0f) - 12582912.0f;  // 1.5 * 2^23: round to integer
  const float y = (x - rounded) * 0.69314718f;
  const float p =
      1.0f + y * (1.0f + y * (0.5f + y * (1.0f / 6 +
                                          y * (1.0f / 24 + y * (1.0f / 120 + y * (1.0f / 720))))));
  const int32_t bits = (static_cast<int32_t>(rounded) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

// Everything about one texel that does not depend on the colour channel.
template <typename T>
struct Texel {
  T lx, ly, lz, vx, vy, vz, hx, hy, hz;
  T nh_raw, nl_raw, nv_raw, nh, nl, nv;
  T raw_rough, alpha, a2, k, q, D, m_l, m_v, G1l, G1v, G, fresnel_w, falloff;
};

// One row of the plane: the sample's light and camera, its flat offsets.
template <typename T>
struct Row {
  const T *L, *C, *I;
  int64_t base3, p0, b;
  T py, inv_w;

  Row(const Scene<T>& sc, int64_t row) {
    b = row / sc.h;
    const int64_t i = row % sc.h;
    base3 = b * 3 * sc.plane, p0 = i * sc.w;
    L = sc.lwp + 3 * b, C = sc.cwp + 3 * b, I = sc.lip + sc.li_channels * b;
    py = T(1) - T(2 * i + 1) / T(sc.h), inv_w = T(1) / T(sc.w);
  }
};

template <typename T, bool kLightPoint, bool kCameraPoint>
FLASHMAT_INLINE Texel<T> texel_at(const Scene<T>& sc, const Row<T>& r, int j) {
  Texel<T> t;
  const int64_t p = r.p0 + j;
  const T px = T(2 * j + 1) * r.inv_w - T(1);
  T lx = r.L[0], ly = r.L[1], lz = r.L[2], vx = r.C[0], vy = r.C[1], vz = r.C[2];
  if (kLightPoint) lx -= px, ly -= r.py;
  if (kCameraPoint) vx -= px, vy -= r.py;
  const T dist_sq = lx * lx + ly * ly + lz * lz;
  const T il = reciprocal_length(lx, ly, lz), iv = reciprocal_length(vx, vy, vz);
  t.lx = lx * il, t.ly = ly * il, t.lz = lz * il;
  t.vx = vx * iv, t.vy = vy * iv, t.vz = vz * iv;
  const T ih = reciprocal_length(t.lx + t.vx, t.ly + t.vy, t.lz + t.vz);
  t.hx = (t.lx + t.vx) * ih, t.hy = (t.ly + t.vy) * ih, t.hz = (t.lz + t.vz) * ih;
  t.falloff = kLightPoint ? T(1) / dist_sq : T(1);
  const T nx = sc.np[r.base3 + p], ny = sc.np[r.base3 + sc.plane + p];
  const T nz = sc.np[r.base3 + 2 * sc.plane + p];
  t.nh_raw = nx * t.hx + ny * t.hy + nz * t.hz;
  t.nl_raw = nx * t.lx + ny * t.ly + nz * t.lz;
  t.nv_raw = nx * t.vx + ny * t.vy + nz * t.vz;
  t.nh = std::max(T(0), t.nh_raw), t.nl = std::max(T(0), t.nl_raw);
  t.nv = std::max(T(0), t.nv_raw);
  const T vh = std::max(T(0), t.vx * t.hx + t.vy * t.hy + t.vz * t.hz);
  t.raw_rough = sc.rp[r.b * sc.plane + p];
  const T rough = std::max(t.raw_rough, T(ggx::kMinRoughness));
  t.alpha = rough * rough, t.a2 = t.alpha * t.alpha, t.k = t.alpha * T(0.5);
  t.q = t.nh * t.nh * (t.a2 - 1) + 1;
  const T qc = std::max(T(0.001), t.q);
  t.D = t.a2 / (T(M_PI) * qc * qc);
  t.m_l = t.nl * (1 - t.k) + t.k, t.m_v = t.nv * (1 - t.k) + t.k;
  t.G1l = T(1) / std::max(T(0.001), t.m_l), t.G1v = T(1) / std::max(T(0.001), t.m_v);
  t.G = t.G1l * t.G1v;
  t.fresnel_w = exp2_loop((T(-5.55473) * vh - T(6.98316)) * vh);
  return t;
}

// One channel's radiance at a texel: (diffuse lobe + specular lobe) * cos * fall-off * I.
template <typename T>
FLASHMAT_INLINE T radiance(const Texel<T>& t, T diffuse, T spec, T intensity) {
  const T F = spec + (1 - spec) * t.fresnel_w;
  return (diffuse * (1 - spec) * T(M_1_PI) + F * t.G * t.D * T(0.25)) * t.nl * t.falloff *
         intensity;
}

template <typename T, bool kLightPoint, bool kCameraPoint>
FLASHMAT_INLINE void forward_row(const Scene<T>& sc, int64_t row, T* out) {
  const Row<T> r(sc, row);
  const int one = sc.li_channels == 1 ? 0 : 1;
  const T I0 = r.I[0], I1 = r.I[one], I2 = r.I[2 * one];
#pragma omp simd
  for (int j = 0; j < int(sc.w); ++j) {
    const Texel<T> t = texel_at<T, kLightPoint, kCameraPoint>(sc, r, j);
    const int64_t a0 = r.base3 + r.p0 + j, a1 = a0 + sc.plane, a2 = a1 + sc.plane;
    out[a0] = radiance(t, sc.dp[a0], sc.sp[a0], I0);
    out[a1] = radiance(t, sc.dp[a1], sc.sp[a1], I1);
    out[a2] = radiance(t, sc.dp[a2], sc.sp[a2], I2);
  }
}

// One colour channel of the backward pass: the diffuse and specular albedo gradients, and
// its share of the weights the roughness and normal gradients need.
template <typename T>
FLASHMAT_INLINE void channel_grads(const Scene<T>& sc, const Texel<T>& t, int64_t at, T gi, T scale,
                                   T gdv, T* gd, T* gs, T& spec_weight, T& value_weight) {
  const T spec = sc.sp[at], diff = sc.dp[at];
  const T F = spec + (1 - spec) * t.fresnel_w;
  spec_weight += gi * F * T(0.25);
  value_weight += gi * (diff * (1 - spec) * T(M_1_PI) + F * gdv);
  gd[at] = gi * scale * (1 - spec) * T(M_1_PI);
  gs[at] = gi * scale * (-diff * T(M_1_PI) + (1 - t.fresnel_w) * gdv);
}

template <typename T, bool kLightPoint, bool kCameraPoint>
FLASHMAT_INLINE void backward_row(const Scene<T>& sc, int64_t row, const T* go, T* gn, T* gd, T* gr,
                                  T* gs) {
  const Row<T> r(sc, row);
  const int one = sc.li_channels == 1 ? 0 : 1;
  const T I0 = r.I[0], I1 = r.I[one], I2 = r.I[2 * one];
#pragma omp simd
  for (int j = 0; j < int(sc.w); ++j) {
    const Texel<T> t = texel_at<T, kLightPoint, kCameraPoint>(sc, r, j);
    const T scale = t.nl * t.falloff, gdv = t.G * t.D * T(0.25);
    // sum_c g_c I_c F_c / 4 (the specular lobe's weight) and the full per-texel value.
    T spec_weight = 0, value_weight = 0;
    const int64_t a0 = r.base3 + r.p0 + j;
    channel_grads(sc, t, a0, go[a0] * I0, scale, gdv, gd, gs, spec_weight, value_weight);
    channel_grads(sc, t, a0 + sc.plane, go[a0 + sc.plane] * I1, scale, gdv, gd, gs, spec_weight,
                  value_weight);
    channel_grads(sc, t, a0 + 2 * sc.plane, go[a0 + 2 * sc.plane] * I2, scale, gdv, gd, gs,
                  spec_weight, value_weight);
    // Derivatives of D and G1 (zero where a max(0.001, .) clamp is active).
    const bool q_free = t.q > T(0.001);
    const T qs = q_free ? t.q : T(1), q3 = qs * qs * qs;
    const T dD_da2 = q_free ? T(1) / (T(M_PI) * qs * qs) - 2 * t.a2 * t.nh * t.nh / (T(M_PI) * q3)
                            : T(1) / (T(M_PI) * T(1e-6));
    const T dD_dnh = q_free ? -4 * t.a2 * t.nh * (t.a2 - 1) / (T(M_PI) * q3) : T(0);
    const T dG1l_dm = t.m_l > T(0.001) ? -t.G1l * t.G1l : T(0);
    const T dG1v_dm = t.m_v > T(0.001) ? -t.G1v * t.G1v : T(0);
    // alpha: D through a2 = alpha^2, G1 through k = alpha / 2 and m = x (1 - k) + k.
    const T dG_dalpha = T(0.5) * (dG1l_dm * (1 - t.nl) * t.G1v + t.G1l * dG1v_dm * (1 - t.nv));
    const T dspec_dalpha = dG_dalpha * t.D + t.G * dD_da2 * 2 * t.alpha;
    gr[r.b * sc.plane + r.p0 + j] = t.raw_rough >= T(ggx::kMinRoughness)
                                        ? spec_weight * scale * dspec_dalpha * 2 * t.raw_rough
                                        : T(0);
    // Normal: through n.l (cosine factor and G1(l)), n.v (G1(v)) and n.h (D).
    const T d_nl = t.nl_raw >= 0 ? value_weight * t.falloff +
                                       spec_weight * scale * t.D * dG1l_dm * (1 - t.k) * t.G1v
                                 : T(0);
    const T d_nv = t.nv_raw >= 0 ? spec_weight * scale * t.D * t.G1l * dG1v_dm * (1 - t.k) : T(0);
    const T d_nh = t.nh_raw >= 0 ? spec_weight * scale * t.G * dD_dnh : T(0);
    gn[a0] = d_nl * t.lx + d_nv * t.vx + d_nh * t.hx;
    gn[a0 + sc.plane] = d_nl * t.ly + d_nv * t.vy + d_nh * t.hy;
    gn[a0 + 2 * sc.plane] = d_nl * t.lz + d_nv * t.vz + d_nh * t.hz;
  }
}

// Calls fn(light_point, camera_point) with the scene's emitter kinds as std::bool_constant,
// so the texel loops see them as compile-time constants.
template <typename T, typename F>
FLASHMAT_INLINE void with_emitter_kinds(const Scene<T>& sc, F&& fn) {
  if (sc.light_point && sc.camera_point)
    fn(std::true_type{}, std::true_type{});
  else if (sc.light_point)
    fn(std::true_type{}, std::false_type{});
  else if (sc.camera_point)
    fn(std::false_type{}, std::true_type{});
  else
    fn(std::false_type{}, std::false_type{});
}

// Rows [begin, end) of each pass.
template <typename T>
FLASHMAT_INLINE void forward_rows(const Scene<T>& sc, int64_t begin, int64_t end, T* out) {
  with_emitter_kinds(sc, [&](auto lp, auto cp) FLASHMAT_LAMBDA_INLINE {
    for (int64_t row = begin; row < end; ++row)
      forward_row<T, decltype(lp)::value, decltype(cp)::value>(sc, row, out);
  });
}

template <typename T>
FLASHMAT_INLINE void backward_rows(const Scene<T>& sc, int64_t begin, int64_t end, const T* go,
                                   T* gn, T* gd, T* gr, T* gs) {
  with_emitter_kinds(sc, [&](auto lp, auto cp) FLASHMAT_LAMBDA_INLINE {
    for (int64_t row = begin; row < end; ++row)
      backward_row<T, decltype(lp)::value, decltype(cp)::value>(sc, row, go, gn, gd, gr, gs);
  });
}

// The float entry points, one machine-code clone per instruction set; double (tests) runs
// the plain build.
FLASHMAT_CLONES void forward_rows_float(const Scene<float>& sc, int64_t begin, int64_t end,
                                        float* out) {
  forward_rows(sc, begin, end, out);
}
FLASHMAT_CLONES void backward_rows_float(const Scene<float>& sc, int64_t begin, int64_t end,
                                         const float* go, float* gn, float* gd, float* gr,
                                         float* gs) {
  backward_rows(sc, begin, end, go, gn, gd, gr, gs);
}

// Rows go to intra-op threads in blocks.
template <typename T>
void forward_kernel(const Scene<T>& sc, T* out) {
  at::parallel_for(0, sc.batch * sc.h, 16, [&](int64_t begin, int64_t end) {
    if constexpr (std::is_same_v<T, float>)
      forward_rows_float(sc, begin, end, out);
    else
      forward_rows(sc, begin, end, out);
  });
}

template <typename T>
void backward_kernel(const Scene<T>& sc, const T* go, T* gn, T* gd, T* gr, T* gs) {
  at::parallel_for(0, sc.batch * sc.h, 16, [&](int64_t begin, int64_t end) {
    if constexpr (std::is_same_v<T, float>)
      backward_rows_float(sc, begin, end, go, gn, gd, gr, gs);
    else
      backward_rows(sc, begin, end, go, gn, gd, gr, gs);
  });
}

template <typename F>
void dispatch(at::ScalarType type, F&& f) {
  if (type == at::kDouble)
    f(double{});
  else
    f(float{});
}

struct RenderFunction : public torch::autograd::Function<RenderFunction> {
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& normal,
                            const at::Tensor& diffuse, const at::Tensor& roughness,
                            const at::Tensor& specular, const at::Tensor& light_where,
                            const at::Tensor& camera_where, const at::Tensor& intensity,
                            bool light_point, bool camera_point) {
    ctx->save_for_backward(
        {normal, diffuse, roughness, specular, light_where, camera_where, intensity});
    ctx->saved_data["light_point"] = light_point;
    ctx->saved_data["camera_point"] = camera_point;
    at::Tensor out =
        at::empty({diffuse.size(0), 3, diffuse.size(2), diffuse.size(3)}, diffuse.options());
    dispatch(out.scalar_type(), [&](auto tag) {
      using T = decltype(tag);
      Scene<T> sc(normal, diffuse, roughness, specular, light_where, camera_where, intensity,
                  light_point, camera_point);
      forward_kernel<T>(sc, out.data_ptr<T>());
    });
    return out;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    auto saved = ctx->get_saved_variables();
    const bool light_point = ctx->saved_data["light_point"].toBool();
    const bool camera_point = ctx->saved_data["camera_point"].toBool();
    const at::Tensor grad_out = grads[0].contiguous().to(saved[1].scalar_type());
    at::Tensor gn = at::empty_like(saved[1]), gd = at::empty_like(saved[1]);
    at::Tensor gr = at::empty(saved[2].sizes(), saved[1].options());
    at::Tensor gs = at::empty_like(saved[1]);
    dispatch(gd.scalar_type(), [&](auto tag) {
      using T = decltype(tag);
      Scene<T> sc(saved[0], saved[1], saved[2], saved[3], saved[4], saved[5], saved[6], light_point,
                  camera_point);
      backward_kernel<T>(sc, grad_out.data_ptr<T>(), gn.data_ptr<T>(), gd.data_ptr<T>(),
                         gr.data_ptr<T>(), gs.data_ptr<T>());
    });
    return {gn, gd, gr, gs, at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

}  // namespace

bool can_render_fused(const Svbrdf& maps, const Light& light) {
  const auto type = maps.diffuse.scalar_type();
  const bool same_type = maps.normal.scalar_type() == type &&
                         maps.roughness.scalar_type() == type &&
                         maps.specular.scalar_type() == type;
  // Gradients for lights and cameras are not derived by hand: those go the tensor path.
  const bool emitter_grad = at::GradMode::is_enabled() && (light.intensity.requires_grad() ||
                                                           light.emitter.where.requires_grad());
  return maps.diffuse.device().is_cpu() && (type == at::kFloat || type == at::kDouble) &&
         same_type && !emitter_grad;
}

at::Tensor render_fused(const Svbrdf& maps, const Light& light, const Camera& camera) {
  return RenderFunction::apply(maps.normal, maps.diffuse, maps.roughness, maps.specular,
                               light.emitter.where, camera.where, light.intensity,
                               light.emitter.kind == Emitter::Kind::kPoint,
                               camera.kind == Emitter::Kind::kPoint);
}

}  // namespace flashmat::detail
