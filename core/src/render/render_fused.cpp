// Fused CPU kernels for `render`: one pass over the texels instead of ~40 full-size
// temporaries, for the forward pass and for a hand-derived backward pass (gradients for the
// four maps; lights and cameras are treated as constants). They evaluate the same formulas as
// ggx.cpp; the RenderFused and gradient tests check the two paths agree.
#include "render_fused.h"

#include <ATen/Parallel.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <cmath>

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

template <typename T>
inline void unit(T x, T y, T z, T out[3], T* length_sq = nullptr) {
  const T l2 = x * x + y * y + z * z;
  if (length_sq) *length_sq = l2;
  const T inv = T(1) / std::sqrt(std::max(l2, T(1e-24)));
  out[0] = x * inv, out[1] = y * inv, out[2] = z * inv;
}

// Everything about one texel that does not depend on the colour channel.
template <typename T>
struct Texel {
  T l[3], v[3], hv[3];
  T nh_raw, nl_raw, nv_raw, nh, nl, nv;
  T rough, alpha, a2, k, q, D, m_l, m_v, G1l, G1v, G, fresnel_w, falloff;

  Texel(const Scene<T>& sc, int64_t b, int64_t i, int64_t j) {
    const int64_t base3 = b * 3 * sc.plane, p = i * sc.w + j;
    const T px = T(2 * j + 1) / T(sc.w) - T(1), py = T(1) - T(2 * i + 1) / T(sc.h);
    const T* L = sc.lwp + 3 * b;
    const T* C = sc.cwp + 3 * b;
    T dist_sq = 1;
    if (sc.light_point) unit(L[0] - px, L[1] - py, L[2], l, &dist_sq); else unit(L[0], L[1], L[2], l);
    if (sc.camera_point) unit(C[0] - px, C[1] - py, C[2], v); else unit(C[0], C[1], C[2], v);
    unit(l[0] + v[0], l[1] + v[1], l[2] + v[2], hv);
    falloff = sc.light_point ? T(1) / dist_sq : T(1);
    const T nx = sc.np[base3 + p], ny = sc.np[base3 + sc.plane + p], nz = sc.np[base3 + 2 * sc.plane + p];
    nh_raw = nx * hv[0] + ny * hv[1] + nz * hv[2];
    nl_raw = nx * l[0] + ny * l[1] + nz * l[2];
    nv_raw = nx * v[0] + ny * v[1] + nz * v[2];
    nh = std::max(T(0), nh_raw), nl = std::max(T(0), nl_raw), nv = std::max(T(0), nv_raw);
    const T vh = std::max(T(0), v[0] * hv[0] + v[1] * hv[1] + v[2] * hv[2]);
    rough = std::max(sc.rp[b * sc.plane + p], T(ggx::kMinRoughness));
    alpha = rough * rough, a2 = alpha * alpha, k = alpha * T(0.5);
    q = nh * nh * (a2 - 1) + 1;
    const T qc = std::max(T(0.001), q);
    D = a2 / (T(M_PI) * qc * qc);
    m_l = nl * (1 - k) + k, m_v = nv * (1 - k) + k;
    G1l = T(1) / std::max(T(0.001), m_l), G1v = T(1) / std::max(T(0.001), m_v);
    G = G1l * G1v;
    fresnel_w = std::exp2((T(-5.55473) * vh - T(6.98316)) * vh);
  }
};

// Calls body(texel, b, p, base3, I) for every texel (b: sample, p: pixel index in the plane,
// base3: offset of the sample's 3-channel block, I: its light intensity); rows go to threads.
template <typename T, typename Body>
void for_each_texel(const Scene<T>& sc, Body&& body) {
  at::parallel_for(0, sc.batch * sc.h, 16, [&](int64_t begin, int64_t end) {
    for (int64_t row = begin; row < end; ++row) {
      const int64_t b = row / sc.h, i = row % sc.h, base3 = b * 3 * sc.plane;
      const T* I = sc.lip + sc.li_channels * b;
      for (int64_t j = 0; j < sc.w; ++j) body(Texel<T>(sc, b, i, j), b, i * sc.w + j, base3, I);
    }
  });
}

template <typename T>
void forward_kernel(const Scene<T>& sc, T* out) {
  for_each_texel(sc, [&](const Texel<T>& t, int64_t, int64_t p, int64_t base3, const T* I) {
    const T scale = t.nl * t.falloff, gd = t.G * t.D * T(0.25);
    for (int c = 0; c < 3; ++c) {
      const int64_t at_c = base3 + c * sc.plane + p;
      const T spec = sc.sp[at_c];
      const T F = spec + (1 - spec) * t.fresnel_w;
      const T value = sc.dp[at_c] * (1 - spec) * T(M_1_PI) + F * gd;
      out[at_c] = value * scale * I[sc.li_channels == 1 ? 0 : c];
    }
  });
}

template <typename T>
void backward_kernel(const Scene<T>& sc, const T* grad_out, T* gn, T* gd, T* gr, T* gs) {
  for_each_texel(sc, [&](const Texel<T>& t, int64_t b, int64_t p, int64_t base3, const T* I) {
    const T scale = t.nl * t.falloff;
    // sum_c g_c I_c F_c / 4 (the specular lobe's weight) and the full per-texel value.
    T spec_weight = 0, value_weight = 0;
    for (int c = 0; c < 3; ++c) {
      const int64_t at_c = base3 + c * sc.plane + p;
      const T gi = grad_out[at_c] * I[sc.li_channels == 1 ? 0 : c];
      const T spec = sc.sp[at_c], diff = sc.dp[at_c];
      const T F = spec + (1 - spec) * t.fresnel_w;
      spec_weight += gi * F * T(0.25);
      value_weight += gi * (diff * (1 - spec) * T(M_1_PI) + F * t.G * t.D * T(0.25));
      gd[at_c] = gi * scale * (1 - spec) * T(M_1_PI);
      gs[at_c] = gi * scale * (-diff * T(M_1_PI) + (1 - t.fresnel_w) * t.G * t.D * T(0.25));
    }
    // Derivatives of D and G1 (zero where a max(0.001, .) clamp is active).
    const bool q_free = t.q > T(0.001);
    const T q3 = t.q * t.q * t.q;
    const T dD_da2 = q_free ? T(1) / (T(M_PI) * t.q * t.q) - 2 * t.a2 * t.nh * t.nh / (T(M_PI) * q3)
                            : T(1) / (T(M_PI) * T(1e-6));
    const T dD_dnh = q_free ? -4 * t.a2 * t.nh * (t.a2 - 1) / (T(M_PI) * q3) : T(0);
    const T dG1l_dm = t.m_l > T(0.001) ? -t.G1l * t.G1l : T(0);
    const T dG1v_dm = t.m_v > T(0.001) ? -t.G1v * t.G1v : T(0);
    // alpha: D through a2 = alpha^2, G1 through k = alpha / 2 and m = x (1 - k) + k.
    const T dG_dalpha = T(0.5) * (dG1l_dm * (1 - t.nl) * t.G1v + t.G1l * dG1v_dm * (1 - t.nv));
    const T dspec_dalpha = dG_dalpha * t.D + t.G * dD_da2 * 2 * t.alpha;
    const T raw_rough = sc.rp[b * sc.plane + p];
    gr[b * sc.plane + p] = raw_rough >= T(ggx::kMinRoughness)
                               ? spec_weight * scale * dspec_dalpha * 2 * raw_rough : T(0);
    // Normal: through n.l (cosine factor and G1(l)), n.v (G1(v)) and n.h (D).
    const T d_nl = t.nl_raw >= 0 ? value_weight * t.falloff +
                                       spec_weight * scale * t.D * dG1l_dm * (1 - t.k) * t.G1v
                                 : T(0);
    const T d_nv = t.nv_raw >= 0 ? spec_weight * scale * t.D * t.G1l * dG1v_dm * (1 - t.k) : T(0);
    const T d_nh = t.nh_raw >= 0 ? spec_weight * scale * t.G * dD_dnh : T(0);
    for (int c = 0; c < 3; ++c) {
      gn[base3 + c * sc.plane + p] = d_nl * t.l[c] + d_nv * t.v[c] + d_nh * t.hv[c];
    }
  });
}

template <typename F>
void dispatch(at::ScalarType type, F&& f) {
  if (type == at::kDouble) f(double{}); else f(float{});
}

struct RenderFunction : public torch::autograd::Function<RenderFunction> {
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& normal,
                            const at::Tensor& diffuse, const at::Tensor& roughness,
                            const at::Tensor& specular, const at::Tensor& light_where,
                            const at::Tensor& camera_where, const at::Tensor& intensity,
                            bool light_point, bool camera_point) {
    ctx->save_for_backward({normal, diffuse, roughness, specular, light_where, camera_where, intensity});
    ctx->saved_data["light_point"] = light_point;
    ctx->saved_data["camera_point"] = camera_point;
    at::Tensor out = at::empty({diffuse.size(0), 3, diffuse.size(2), diffuse.size(3)}, diffuse.options());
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
      Scene<T> sc(saved[0], saved[1], saved[2], saved[3], saved[4], saved[5], saved[6],
                  light_point, camera_point);
      backward_kernel<T>(sc, grad_out.data_ptr<T>(), gn.data_ptr<T>(), gd.data_ptr<T>(),
                         gr.data_ptr<T>(), gs.data_ptr<T>());
    });
    return {gn, gd, gr, gs, at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

}  // namespace

bool can_render_fused(const Svbrdf& maps, const Light& light) {
  const auto type = maps.diffuse.scalar_type();
  const bool same_type = maps.normal.scalar_type() == type && maps.roughness.scalar_type() == type &&
                         maps.specular.scalar_type() == type;
  // Gradients for lights and cameras are not derived by hand: those go the tensor path.
  const bool emitter_grad = at::GradMode::is_enabled() &&
                            (light.intensity.requires_grad() || light.emitter.where.requires_grad());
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
