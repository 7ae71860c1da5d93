// flashmat-capture (what `flashmat capture PHOTO -o DIR` runs): the whole capture in this
// process, no server: prepare the photo, run flashmat::Predictor, and write the same folder
// `flashmat download` writes (capture_folder.h). The only client program that links torch.
#include <chrono>
#include <filesystem>
#include <iostream>

#include "flashmat/base/error.h"
#include "flashmat/capture/capture.h"
#include "flashmat/client/api_client.h"
#include "flashmat/client/capture_folder.h"
#include "flashmat/client/cli.h"
#include "flashmat/export/export.h"
#include "flashmat/export/relief.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/maps/svbrdf.h"  // to_unit_interval
#include "flashmat/model/inference.h"

namespace flashmat::client {
namespace {

// The maps made to wrap around (relief.h) on their [1,10,H,W] unit-interval planes, as the
// server's torch engine does for `tileable`.
Svbrdf tileable(const Svbrdf& maps) {
  at::Tensor t = to_unit_interval(maps.to(at::kFloat)).contiguous();
  make_svbrdf_planes_tileable(t.data_ptr<float>(), int(t.size(3)), int(t.size(2)));
  return from_unit_interval(t);
}

// The maps as export.h's full-precision planes, what the server keeps in svbrdf.bin.
MapFloats full_precision(const Svbrdf& maps) {
  at::Tensor t = to_unit_interval(maps.to(at::kFloat)).clamp(0, 1).contiguous();
  const float* data = t.data_ptr<float>();
  return {int(t.size(3)), int(t.size(2)), std::vector<float>(data, data + t.numel())};
}

int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The four maps, then height and AO from the normal map as written (as the server derives
// them); returns the map PNGs for the exports.
MapPngs write_maps(CaptureFolder& folder, const Svbrdf& maps) {
  MapPngs pngs{encode_map_png(maps, MapKind::kNormal), encode_map_png(maps, MapKind::kDiffuse),
               encode_map_png(maps, MapKind::kRoughness), encode_map_png(maps, MapKind::kSpecular)};
  folder.write_map("normal", pngs.normal);
  folder.write_map("diffuse", pngs.diffuse);
  folder.write_map("roughness", pngs.roughness);
  folder.write_map("specular", pngs.specular);
  const ReliefPngs relief = relief_pngs(pngs.normal);
  folder.write_map("height", relief.height.png);
  folder.write_map("ao", relief.ao);
  return pngs;
}

// Exports from the maps as written, as the server makes them from its stored maps: STEM.glb,
// and each PNG set unpacked in its own folder FORMAT/.
void write_exports(CaptureFolder& folder, const Exports& exports, const MapPngs& pngs,
                   const Svbrdf& maps, const std::string& stem) {
  const MapFloats planes = exports.bits == 16 ? full_precision(maps) : MapFloats{};
  for (const auto& f : exports.formats) {
    if (f == "glb") {
      GlbOptions go;
      go.name = "flashmat " + stem;
      folder.write_file(stem + ".glb", export_glb(pngs, go));
      continue;
    }
    const std::vector<ExportFile> files = exports.bits == 16 ? export_map_set(planes, f, stem, 16)
                                                             : export_map_set(pngs, f, stem);
    for (const auto& file : files) folder.write_file(f + "/" + file.name, file.bytes);
  }
}

// The capture resource a server would return for this capture (proto::capture_json), without
// an id: no server made it.
proto::CaptureResource describe(const proto::CaptureParams& params, const std::string& photo_path,
                                const std::vector<uint8_t>& photo_bytes, const Prediction& p,
                                const Predictor& predictor, int64_t started_ms) {
  proto::CaptureResource resource;
  resource.state = proto::CaptureState::kDone;
  resource.created_at = resource.updated_at = proto::format_time(started_ms);
  resource.started_at = resource.created_at;
  resource.finished_at = proto::format_time(now_ms());
  resource.params = params;
  resource.params.name =
      proto::capture_name_from(std::filesystem::path(photo_path).filename().string());
  resource.photo = capture::summarize(p.photo);
  resource.photo.bytes = static_cast<int64_t>(photo_bytes.size());
  resource.photo.content_type = sniff_content_type(photo_bytes);
  resource.timings = {{"prepare", p.timings.prepare_ms},
                      {"inference", p.timings.inference_ms},
                      {"decode", p.timings.decode_ms},
                      {"total", p.timings.total_ms}};
  if (p.timings.upsample_ms > 0) resource.timings["upsample"] = p.timings.upsample_ms;
  if (p.refinement) {
    resource.timings["refine"] = p.timings.refine_ms;
    resource.refinement = capture::summarize(*p.refinement, params.refine);
  }
  resource.attempts = 1;
  resource.content_sha256 = proto::content_sha256(photo_bytes, params);
  resource.model = predictor.description();
  resource.model_trained = predictor.trained();
  return resource;
}

int offline_capture(const ParsedArgs& args, std::ostream& out, std::ostream& err) {
  const int64_t started_ms = now_ms();
  try {
    const std::string photo_path = args.positional.at(0);
    const proto::CaptureParams params = capture_params(args, proto::kDefaultMaxResolution);
    const Exports exports = exports_arg(args);

    PredictorOptions po;
    po.model_path = args.value("--model");
    po.allow_untrained = args.flag("--allow-untrained");
    po.threads = args.number("--threads", 0, 0, 256);
    po.symmetries = params.symmetries.value_or(kDefaultSymmetries);
    if (po.threads > 0) at::set_num_threads(po.threads);
    auto predictor = Predictor::load(po);

    const std::vector<uint8_t> photo_bytes = read_file(photo_path);
    Prediction p =
        predictor->predict_photo(photo_bytes, capture::photo_options(params), 0, params.refine);
    if (params.tileable) p.maps = tileable(p.maps);

    CaptureFolder folder(args.value("--output"));
    const MapPngs pngs = write_maps(folder, p.maps);
    write_exports(folder, exports, pngs, p.maps, std::filesystem::path(photo_path).stem().string());
    PngOptions srgb;
    srgb.srgb = true;
    folder.write_input(encode_png(p.input[0].clamp(0, 1), srgb));
    const proto::CaptureResource resource =
        describe(params, photo_path, photo_bytes, p, *predictor, started_ms);
    folder.finish(resource);
    out << photo_path << "  done  " << static_cast<int>(p.timings.total_ms) << " ms"
        << (predictor->trained() ? "" : "  (untrained model)")
        << (resource.refinement ? "  " + refinement_text(*resource.refinement) : "")
        << "  saved to " << folder.dir()
        << "\n";
    return 0;
  } catch (const UsageError& e) {
    err << "flashmat capture: " << e.what() << "\n" << command_usage("capture");
    return 2;
  } catch (const Error& e) {
    err << "flashmat: error: " << e.what() << " (" << error_code_name(e.code()) << ")\n";
    return 1;
  } catch (const std::exception& e) {
    err << "flashmat: error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace
}  // namespace flashmat::client

int main(int argc, char** argv) {
  using namespace flashmat::client;
  const std::vector<std::string> all(argv + 1, argv + argc);
  if (all.size() == 1 && all[0] == "--version") {
    std::cout << "flashmat-capture " << FLASHMAT_VERSION << "\n";
    return 0;
  }
  for (const auto& a : all)
    if (a == "--help" || a == "-h") {
      std::cout << command_usage("capture");
      return 0;
    }
  try {
    const ParsedArgs parsed = flashmat::args::parse_args(all, capture_spec());
    if (parsed.positional.size() != 1 || parsed.value("--output").empty())
      throw UsageError("needs PHOTO and -o DIR");
    return offline_capture(parsed, std::cout, std::cerr);
  } catch (const UsageError& e) {
    // The same usage text as `flashmat capture --help`: one list of the flags that work.
    std::cerr << "flashmat capture: " << e.what() << "\n" << command_usage("capture");
    return 2;
  }
}
