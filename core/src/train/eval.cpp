// Evaluation metrics, baselines and reports; see eval.h.
#include "flashmat/train/eval.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/model/inference.h"
#include "flashmat/render/render.h"

namespace flashmat {

const std::vector<std::array<double, 3>> kEvaluationLights = {
    {0.0, 0.0, 2.1445},                                                         // the flash
    {0.8, 0.8, 2.0},    {-0.8, 0.8, 2.0}, {-0.8, -0.8, 2.0}, {0.8, -0.8, 2.0},  // ring
    {1.6, 0.0, 0.9},    {0.0, 1.6, 0.9},  {-1.2, -1.2, 1.0},                    // low, grazing
};

namespace {

// The mean of per-sample metrics, weighted by their sample counts.
EvalMetrics average(const std::vector<EvalMetrics>& list) {
  EvalMetrics m;
  for (const EvalMetrics& e : list) {
    const double w = double(e.samples);
    m.normal += e.normal * w;
    m.diffuse += e.diffuse * w;
    m.roughness += e.roughness * w;
    m.specular += e.specular * w;
    m.rendering += e.rendering * w;
    m.relit += e.relit * w;
    m.samples += e.samples;
  }
  const double n = double(std::max<int64_t>(m.samples, 1));
  m.normal /= n;
  m.diffuse /= n;
  m.roughness /= n;
  m.specular /= n;
  m.rendering /= n;
  m.relit /= n;
  return m;
}

}  // namespace

EvalSet procedural_eval_set(const SynthConfig& config, int64_t samples, uint64_t seed,
                            const std::function<bool(const Svbrdf&)>& keep) {
  if (samples < 1) throw Error(ErrorCode::kInvalidArgument, "evaluation needs >= 1 sample");
  SynthConfig c = config;
  c.device = "cpu";
  Synthesizer synth(c);
  at::Generator gen = make_cpu_generator(seed);
  std::vector<at::Tensor> photos;
  std::vector<Svbrdf> maps;
  std::vector<std::string> groups;
  constexpr int64_t kMaxDraws = 1000;  // batches, bounding a filter that keeps too little
  for (int64_t draws = 0; int64_t(groups.size()) < samples; ++draws) {
    if (draws == kMaxDraws)
      throw Error(ErrorCode::kInvalidArgument, "evaluation filter kept too few samples");
    const int64_t want = samples - int64_t(groups.size());
    SynthesisBatch b = synth.next(keep ? 8 : std::min<int64_t>(8, want), gen);
    for (int64_t i = 0; i < b.photo.size(0) && int64_t(groups.size()) < samples; ++i) {
      Svbrdf one = b.maps.slice(i, 1);
      if (keep && !keep(one)) continue;
      photos.push_back(b.photo.narrow(0, i, 1));
      maps.push_back(std::move(one));
      // the synthesizer's batches are on the CPU
      groups.push_back(material_class_names().at(size_t(b.class_ids[i].item<int64_t>())));
    }
  }
  return {at::cat(photos, 0), cat(maps),
          "procedural seed " + std::to_string(seed) + ", generator version " +
              std::to_string(c.version),
          std::move(groups)};
}

EvalSet only_groups(const EvalSet& set, const std::vector<std::string>& groups) {
  if (set.groups.empty())
    throw Error(ErrorCode::kInvalidArgument, "this set's samples have no classes to select");
  std::string names;
  for (const auto& g : groups) names += (names.empty() ? "" : ", ") + g;
  std::vector<int64_t> keep;
  std::vector<std::string> kept;
  for (size_t i = 0; i < set.groups.size(); ++i) {
    if (std::find(groups.begin(), groups.end(), set.groups[i]) == groups.end()) continue;
    keep.push_back(int64_t(i));
    kept.push_back(set.groups[i]);
  }
  if (keep.empty())
    throw Error(ErrorCode::kInvalidArgument, "no sample of " + set.source + " is " + names);
  const at::Tensor index = at::tensor(keep, at::kLong);
  auto pick = [&](const at::Tensor& t) { return t.index_select(0, index); };
  return {pick(set.photos),
          {pick(set.maps.normal), pick(set.maps.diffuse), pick(set.maps.roughness),
           pick(set.maps.specular)},
          set.source + ", only " + names,
          std::move(kept)};
}

EvalSet dataset_eval_set(const std::string& dir, int64_t resolution, int64_t max_samples) {
  DatasetFolder folder(dir);
  if (folder.size() == 0) throw Error(ErrorCode::kIoError, "dataset folder " + dir + " is empty");
  const size_t n =
      max_samples > 0 ? std::min<size_t>(folder.size(), size_t(max_samples)) : folder.size();
  std::vector<at::Tensor> photos;
  std::vector<Svbrdf> maps;
  for (size_t i = 0; i < n; ++i) {
    DatasetSample s = folder.load(i);
    const int64_t size = s.input.size(2);
    if (size < resolution) {
      throw Error(ErrorCode::kInvalidArgument, folder.path(i).string() + ": tiles of " +
                                                   std::to_string(size) + " px are smaller than " +
                                                   std::to_string(resolution));
    }
    const int64_t o = (size - resolution) / 2;
    auto crop = [&](const at::Tensor& t) {
      return t.narrow(2, o, resolution).narrow(3, o, resolution);
    };
    photos.push_back(crop(s.input));
    maps.push_back(
        {crop(s.maps.normal), crop(s.maps.diffuse), crop(s.maps.roughness), crop(s.maps.specular)});
  }
  return {at::cat(photos, 0).contiguous(), cat(maps), dir, {}};  // no classes in a dataset
}

EvalSet photo_folder_set(const std::string& dir, const PhotoOptions& options) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(ErrorCode::kIoError, "no photo folder " + dir);
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (entry.is_regular_file() && (ext == ".jpg" || ext == ".jpeg" || ext == ".png"))
      files.push_back(entry.path());
  }
  if (files.empty()) throw Error(ErrorCode::kIoError, "no .jpg or .png photos in " + dir);
  std::sort(files.begin(), files.end());
  std::vector<at::Tensor> photos;
  std::string names;
  for (const auto& f : files) {
    photos.push_back(image_to_tensor(prepare_photo(read_file_bytes(f), options).linear));
    names += (names.empty() ? "" : ", ") + f.filename().string();
  }
  return {at::cat(photos, 0), Svbrdf{}, dir + " (" + names + ")", {}};
}

Light evaluation_point_light(const std::array<double, 3>& p, int64_t batch,
                             const at::TensorOptions& options) {
  return {{Emitter::Kind::kPoint,
           at::tensor({p[0], p[1], p[2]}, options).view({1, 3}).expand({batch, 3})},
          at::full({batch, 1}, M_PI * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]), options)};
}

at::Tensor evaluation_render(const Svbrdf& maps, size_t index) {
  const auto opts = maps.diffuse.options();
  const int64_t b = maps.batch();
  const Light light = evaluation_point_light(kEvaluationLights.at(index), b, opts);
  return render(maps, light, FlashGeometry().camera(b, opts)).clamp(0.0, 1.0);
}

EvalMetrics evaluate(const MapPredictor& method, const EvalSet& set, int64_t batch,
                     std::vector<EvalMetrics>* per_sample) {
  if (set.size() == 0 || batch < 1) {
    throw Error(ErrorCode::kInvalidArgument, "evaluation needs samples and a batch >= 1");
  }
  at::NoGradGuard no_grad;
  auto rmse = [](const at::Tensor& a, const at::Tensor& b) {  // per sample [B]
    return (a - b).square().flatten(1).mean(1).sqrt();
  };
  auto values = [](const at::Tensor& t) {
    const at::Tensor c = t.to(at::kCPU, at::kDouble).contiguous();
    return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
  };
  std::vector<EvalMetrics> samples;
  samples.reserve(size_t(set.size()));
  for (int64_t start = 0; start < set.size(); start += batch) {
    const int64_t len = std::min(batch, set.size() - start);
    const Svbrdf gt = set.maps.slice(start, len);
    Svbrdf pred = method(set.photos.narrow(0, start, len)).to(at::kFloat);
    pred.check();
    at::Tensor rendering = at::zeros({len}, at::kDouble);
    at::Tensor relit = at::zeros({len}, at::kDouble);
    for (size_t l = 0; l < kEvaluationLights.size(); ++l) {
      at::Tensor e = rmse(evaluation_render(pred, l), evaluation_render(gt, l)).to(at::kDouble);
      rendering += e;
      if (l != kFlashLightIndex) relit += e;
    }
    rendering /= double(kEvaluationLights.size());
    relit /= double(kEvaluationLights.size() - 1);
    const auto normal = values(rmse((pred.normal + 1) * 0.5, (gt.normal + 1) * 0.5));
    const auto diffuse = values(rmse(pred.diffuse, gt.diffuse));
    const auto roughness = values(rmse(pred.roughness, gt.roughness));
    const auto specular = values(rmse(pred.specular, gt.specular));
    const auto render = values(rendering);
    const auto novel = values(relit);
    for (int64_t i = 0; i < len; ++i) {
      samples.push_back({normal[i], diffuse[i], roughness[i], specular[i], render[i], novel[i], 1});
    }
  }
  const EvalMetrics m = average(samples);
  if (per_sample) *per_sample = std::move(samples);
  return m;
}

namespace {
// Maps reduced to the network's side (area average; normals renormalised) and upsampled
// bicubically back to their own.
Svbrdf bicubic_from_network_side(const Svbrdf& maps) {
  auto reduce = [](const at::Tensor& x) {
    return at::adaptive_avg_pool2d(x, {kNetworkResolution, kNetworkResolution});
  };
  const at::Tensor n = reduce(maps.normal);
  const Svbrdf low{unit_length(n, 1e-6), reduce(maps.diffuse), reduce(maps.roughness),
                   reduce(maps.specular)};
  return upsample_bicubic(low, maps.height(), maps.width());
}

}  // namespace

NamedMetrics error_attribution(const MapPredictor& method, const EvalSet& set, int64_t batch) {
  if (!set.maps.diffuse.defined()) {
    throw Error(ErrorCode::kInvalidArgument, "error attribution needs ground-truth maps");
  }
  // The method's maps once, then each variant of them against the truth.
  std::vector<Svbrdf> predicted;
  for (int64_t start = 0; start < set.size(); start += batch) {
    const int64_t len = std::min(batch, set.size() - start);
    predicted.push_back(method(set.photos.narrow(0, start, len)).to(at::kFloat));
  }
  const Svbrdf all = cat(predicted);
  using Variant = std::function<Svbrdf(const Svbrdf& pred, const Svbrdf& truth)>;
  const std::vector<std::pair<std::string, Variant>> variants = {
      {"method", [](const Svbrdf& p, const Svbrdf&) { return p; }},
      {"true normal",
       [](const Svbrdf& p, const Svbrdf& t) {
         return Svbrdf{t.normal, p.diffuse, p.roughness, p.specular};
       }},
      {"true diffuse",
       [](const Svbrdf& p, const Svbrdf& t) {
         return Svbrdf{p.normal, t.diffuse, p.roughness, p.specular};
       }},
      {"diffuse level corrected",
       [](const Svbrdf& p, const Svbrdf& t) {
         const at::Tensor gain =
             t.diffuse.mean({2, 3}, true) / p.diffuse.mean({2, 3}, true).clamp_min(1e-4);
         return Svbrdf{p.normal, (p.diffuse * gain).clamp(0, 1), p.roughness, p.specular};
       }},
      {"true roughness",
       [](const Svbrdf& p, const Svbrdf& t) {
         return Svbrdf{p.normal, p.diffuse, t.roughness, p.specular};
       }},
      {"true specular",
       [](const Svbrdf& p, const Svbrdf& t) {
         return Svbrdf{p.normal, p.diffuse, p.roughness, t.specular};
       }},
      {"all true but the normal",
       [](const Svbrdf& p, const Svbrdf& t) {
         return Svbrdf{p.normal, t.diffuse, t.roughness, t.specular};
       }},
  };
  NamedMetrics out;
  for (const auto& [name, variant] : variants)
    out.emplace_back(name, evaluate(replay_method(variant(all, set.maps)), set, batch));
  const int64_t side = set.photos.size(3);
  if (side > kNetworkResolution && side % kNetworkResolution == 0) {
    // Above the network's side: how much the detail above it is worth at all. The truth
    // reduced to the network's side and upsampled bicubically is the best any 256 px answer
    // upsampled can be; the method's maps reduced and upsampled the same way, plus the
    // truth's own detail above 256 px, is what a perfect recovery of that detail would reach.
    const Svbrdf truth_low = bicubic_from_network_side(set.maps);
    const Svbrdf method_low = bicubic_from_network_side(all);
    const Svbrdf& t = set.maps;
    const at::Tensor normal = unit_length(method_low.normal + (t.normal - truth_low.normal), 1e-6);
    auto plus_detail = [](const at::Tensor& low, const at::Tensor& truth,
                          const at::Tensor& truth_low) {
      return (low + truth - truth_low).clamp(0, 1);
    };
    const Svbrdf detailed{normal, plus_detail(method_low.diffuse, t.diffuse, truth_low.diffuse),
                          plus_detail(method_low.roughness, t.roughness, truth_low.roughness),
                          plus_detail(method_low.specular, t.specular, truth_low.specular)};
    out.emplace_back("its maps at 256 px, bicubic",
                     evaluate(replay_method(method_low), set, batch));
    out.emplace_back("the same with the true detail above 256 px",
                     evaluate(replay_method(detailed), set, batch));
    out.emplace_back("the truth at 256 px, bicubic",
                     evaluate(replay_method(truth_low), set, batch));
  }
  return out;
}

MapPredictor replay_method(Svbrdf all) {
  int64_t next = 0;
  return [all = std::move(all), next](const at::Tensor& photos) mutable {
    const int64_t len = photos.size(0);
    if (next + len > all.batch())
      throw Error(ErrorCode::kInvalidArgument, "replay_method: asked past the set's end");
    const Svbrdf s = all.slice(next, len);
    next += len;
    return s;
  };
}

NamedMetrics average_by_group(const std::vector<EvalMetrics>& per_sample,
                              const std::vector<std::string>& groups) {
  if (per_sample.empty() || per_sample.size() != groups.size()) {
    throw Error(ErrorCode::kInvalidArgument, "grouping needs one group per sample (" +
                                                 std::to_string(per_sample.size()) + " samples, " +
                                                 std::to_string(groups.size()) + " groups)");
  }
  std::map<std::string, std::vector<EvalMetrics>> members;
  for (size_t i = 0; i < groups.size(); ++i) members[groups[i]].push_back(per_sample[i]);
  NamedMetrics out;
  for (const auto& [name, list] : members) out.emplace_back(name, average(list));
  return out;
}

MapPredictor naive_baseline() {
  return [](const at::Tensor& photos) {
    Svbrdf maps = constant_svbrdf(photos.size(0), photos.size(2), photos.size(3), 0.0, 0.5, 0.04,
                                  photos.options().dtype(at::kFloat));
    maps.diffuse = photos.to(at::kFloat).clamp(0.0, 1.0);
    return maps;
  };
}

MapPredictor constant_maps_baseline(const Svbrdf& mean) {
  return [mean](const at::Tensor& photos) {
    const auto size = std::vector<int64_t>{photos.size(0), -1, photos.size(2), photos.size(3)};
    return Svbrdf{mean.normal.expand(size).contiguous(), mean.diffuse.expand(size).contiguous(),
                  mean.roughness.expand(size).contiguous(),
                  mean.specular.expand(size).contiguous()};
  };
}

Svbrdf training_mean_maps(const SynthConfig& config, int64_t samples, uint64_t seed) {
  const EvalSet set = procedural_eval_set(config, samples, seed);
  auto mean = [](const at::Tensor& t) { return t.mean({0, 2, 3}, true); };
  at::Tensor n = mean(set.maps.normal);
  return {unit_length(n, 1e-6), mean(set.maps.diffuse), mean(set.maps.roughness),
          mean(set.maps.specular)};
}

MapPredictor network_method(UNet net, bool bf16, int symmetries) {
  net->eval();
  symmetry_codes(symmetries);  // refuse a bad count now, not at the first batch
  return [net, bf16, symmetries](const at::Tensor& photos) {
    return predict_symmetrised(net, photos, symmetries, bf16);
  };
}

MapPredictor upsampled_method(MapPredictor method, bool guided) {
  return [method = std::move(method), guided](const at::Tensor& photos) {
    const int64_t side = photos.size(3);
    if (side <= kNetworkResolution) return method(photos);
    const at::Tensor low = reduce_photo(photos, kNetworkResolution, kNetworkResolution);
    const Svbrdf maps = method(low);
    std::vector<Svbrdf> parts;
    for (int64_t b = 0; b < photos.size(0); ++b) {
      const Svbrdf one = maps.slice(b, 1);
      parts.push_back(guided ? upsample_maps(one, photos.narrow(0, b, 1))
                             : upsample_bicubic(one, photos.size(2), side));
    }
    return cat(parts);
  };
}

MapPredictor refined_method(MapPredictor method, const RefineOptions& options) {
  return [method = std::move(method), options](const at::Tensor& photos) {
    return refine_maps(method(photos), photos, options);
  };
}

MapPredictor slope_gain_method(MapPredictor method, double gain) {
  if (!(gain >= kMinSlopeGain && gain <= kMaxSlopeGain)) {
    std::ostringstream msg;
    msg << "slope gain must be in [" << kMinSlopeGain << ", " << kMaxSlopeGain << "], got "
        << gain;
    throw Error(ErrorCode::kInvalidArgument, msg.str());
  }
  return [method = std::move(method), gain](const at::Tensor& photos) {
    Svbrdf maps = method(photos);
    maps.normal = scale_slopes(maps.normal, at::scalar_tensor(gain));
    return maps;
  };
}

std::string metrics_json(const std::vector<std::pair<std::string, EvalMetrics>>& results,
                         const std::string& set_description) {
  nlohmann::json methods = nlohmann::json::object();
  int64_t samples = 0;
  for (const auto& [name, m] : results) {
    methods[name] = {{"rmse_rendering", m.rendering},
                     {"rmse_novel_lights", m.relit},
                     {"rmse_normal", m.normal},
                     {"rmse_diffuse", m.diffuse},
                     {"rmse_specular", m.specular},
                     {"rmse_roughness", m.roughness}};
    samples = m.samples;
  }
  nlohmann::json j = {{"set", set_description},
                      {"samples", samples},
                      {"lights", kEvaluationLights.size()},
                      {"methods", methods}};
  return j.dump(2);
}

std::string metrics_markdown(const std::vector<std::pair<std::string, EvalMetrics>>& results) {
  std::ostringstream s;
  s << "| method | re-rendering | novel lights | normal | diffuse | specular | roughness |\n"
    << "|---|---|---|---|---|---|---|\n";
  char buf[200];
  for (const auto& [name, m] : results) {
    std::snprintf(buf, sizeof buf, "| %s | %.4f | %.4f | %.4f | %.4f | %.4f | %.4f |\n",
                  name.c_str(), m.rendering, m.relit, m.normal, m.diffuse, m.specular,
                  m.roughness);
    s << buf;
  }
  return s.str();
}

std::string group_markdown(const std::vector<std::pair<std::string, NamedMetrics>>& by_method) {
  if (by_method.size() < 2) {
    throw Error(ErrorCode::kInvalidArgument, "a group table needs at least two methods");
  }
  const auto& first = by_method[0].second;
  for (const auto& [name, groups] : by_method) {
    bool same = groups.size() == first.size();
    for (size_t g = 0; same && g < groups.size(); ++g) same = groups[g].first == first[g].first;
    if (!same) throw Error(ErrorCode::kInvalidArgument, "method " + name + " has other groups");
  }
  std::ostringstream s;
  s << "| group | samples |";
  for (const auto& [name, groups] : by_method) s << " " << name << " re-rendering |";
  s << " " << by_method[0].first << " / " << by_method[1].first << " | " << by_method[0].first
    << " normal | diffuse | specular | roughness |\n|---|---|";
  for (size_t i = 0; i < by_method.size() + 5; ++i) s << "---|";
  s << "\n";
  char buf[64];
  for (size_t g = 0; g < first.size(); ++g) {
    const EvalMetrics& m = first[g].second;
    s << "| " << first[g].first << " | " << m.samples << " |";
    for (const auto& [name, groups] : by_method) {
      std::snprintf(buf, sizeof buf, " %.4f |", groups[g].second.rendering);
      s << buf;
    }
    const double other = by_method[1].second[g].second.rendering;
    std::snprintf(buf, sizeof buf, " %.3f |", other > 0 ? m.rendering / other : 0.0);
    s << buf;
    std::snprintf(buf, sizeof buf, " %.4f | %.4f | %.4f | %.4f |\n", m.normal, m.diffuse,
                  m.specular, m.roughness);
    s << buf;
  }
  return s.str();
}

namespace {

// [C,H,W] in [0,1] -> tile x tile BGR 8-bit.
cv::Mat to_tile(const at::Tensor& chw, int tile, bool srgb) {
  at::Tensor t = chw.to(at::kCPU, at::kFloat).clamp(0, 1);
  if (t.size(0) == 1) t = t.expand({3, -1, -1});
  if (srgb) t = linear_to_srgb(t);
  t = (t * 255).round().to(at::kByte).permute({1, 2, 0}).contiguous();
  cv::Mat rgb(int(t.size(0)), int(t.size(1)), CV_8UC3, t.data_ptr()), bgr, out;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  cv::resize(bgr, out, {tile, tile}, 0, 0, cv::INTER_AREA);
  return out;
}

}  // namespace

void write_contact_sheet(const std::string& path, const EvalSet& set,
                         const std::vector<std::pair<std::string, MapPredictor>>& methods, int rows,
                         int tile) {
  at::NoGradGuard no_grad;
  const int n = int(std::min<int64_t>(rows, set.size()));
  if (n < 1 || tile < 16)
    throw Error(ErrorCode::kInvalidArgument, "contact sheet: nothing to draw");
  const bool has_truth = set.maps.normal.defined();
  const int groups = int(has_truth) + int(methods.size()), per_group = 6, header = 24;
  if (groups < 1) throw Error(ErrorCode::kInvalidArgument, "contact sheet: nothing to draw");
  const int cols = 1 + groups * per_group;
  cv::Mat sheet(header + n * tile, cols * tile, CV_8UC3, cv::Scalar(255, 255, 255));
  auto label = [&](const std::string& text, int col) {
    cv::putText(sheet, text, {col * tile + 4, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  };
  label("input", 0);
  std::vector<std::string> names;
  if (has_truth) names.push_back("ground truth");
  for (const auto& m : methods) names.push_back(m.first);
  const char* parts[] = {"normal", "diffuse", "rough", "spec", "light A", "light B"};
  for (int g = 0; g < groups; ++g) {
    for (int p = 0; p < per_group; ++p) {
      label(p == 0 ? names[g] + ": " + parts[p] : parts[p], 1 + g * per_group + p);
    }
  }
  const at::Tensor photos = set.photos.narrow(0, 0, n);
  std::vector<Svbrdf> all;
  if (has_truth) all.push_back(set.maps.slice(0, n));
  for (const auto& m : methods) all.push_back(m.second(photos).to(at::kFloat));
  for (int g = 0; g < groups; ++g) {
    const Svbrdf& maps = all[g];
    const at::Tensor a = evaluation_render(maps, 2), b = evaluation_render(maps, 6);
    for (int r = 0; r < n; ++r) {
      const std::vector<std::pair<at::Tensor, bool>> tiles = {{(maps.normal[r] + 1) * 0.5, false},
                                                              {maps.diffuse[r], false},
                                                              {maps.roughness[r], false},
                                                              {maps.specular[r], false},
                                                              {a[r], true},
                                                              {b[r], true}};
      for (int p = 0; p < per_group; ++p) {
        to_tile(tiles[p].first, tile, tiles[p].second)
            .copyTo(sheet(cv::Rect((1 + g * per_group + p) * tile, header + r * tile, tile, tile)));
      }
    }
  }
  for (int r = 0; r < n; ++r) {
    to_tile(photos[r], tile, true).copyTo(sheet(cv::Rect(0, header + r * tile, tile, tile)));
  }
  if (!cv::imwrite(path, sheet)) throw Error(ErrorCode::kIoError, "cannot write " + path);
}

}  // namespace flashmat
