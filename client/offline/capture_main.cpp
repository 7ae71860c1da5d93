// flashmat-capture (what `flashmat capture PHOTO -o DIR` runs): the whole capture in this
// process, no server: prepare the photo, run flashmat::Predictor, write the maps
// (flashmat/map_io), input.png and capture.json. The only client program that links torch.
#include <array>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "flashmat/base/error.h"
#include "flashmat/base/file_io.h"
#include "flashmat/capture/capture.h"
#include "flashmat/client/api_client.h"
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

int offline_capture(const ParsedArgs& args, std::ostream& out, std::ostream& err) {
  namespace fsys = std::filesystem;
  const int64_t started_ms = now_ms();
  try {
    const std::string photo_path = args.positional.at(0);
    const std::string dir = args.value("--output");
    const proto::CaptureParams params = capture_params(args, proto::kDefaultMaxResolution);
    const Exports exports = exports_arg(args);

    PredictorOptions po;
    po.model_path = args.value("--model");
    po.allow_untrained = args.flag("--allow-untrained");
    po.threads = to_int(args, "--threads", 0, 0, 256);
    po.symmetries = params.symmetries.value_or(kDefaultSymmetries);
    if (po.threads > 0) at::set_num_threads(po.threads);
    auto predictor = Predictor::load(po);

    const PhotoOptions photo = capture::photo_options(params);
    const std::vector<uint8_t> photo_bytes = read_file(photo_path);
    Prediction p = predictor->predict_photo(photo_bytes, photo);
    if (params.tileable) p.maps = tileable(p.maps);

    fsys::create_directories(dir);
    write_maps(dir, p.maps);
    // Height and AO from the normal map as written, as the server derives them.
    const std::vector<uint8_t> normal_png = read_file_bytes(fsys::path(dir) / "normal.png");
    const ReliefPngs relief = relief_pngs(normal_png);
    const HeightPng& height = relief.height;
    write_file_atomic((fsys::path(dir) / "height.png").string(), height.png.data(), height.png.size());
    write_file_atomic((fsys::path(dir) / "ao.png").string(), relief.ao.data(), relief.ao.size());
    // Exports from the maps as written, as the server makes them from its stored maps:
    // DIR/STEM.glb, and each PNG set in its own folder DIR/FORMAT/.
    const std::string stem = fsys::path(photo_path).stem().string();
    const MapPngs pngs{normal_png, read_file_bytes(fsys::path(dir) / "diffuse.png"),
                       read_file_bytes(fsys::path(dir) / "roughness.png"),
                       read_file_bytes(fsys::path(dir) / "specular.png")};
    const MapFloats planes = exports.bits == 16 ? full_precision(p.maps) : MapFloats{};
    for (const auto& f : exports.formats) {
      if (f == "glb") {
        GlbOptions go;
        go.name = "flashmat " + stem;
        const std::vector<uint8_t> glb = export_glb(pngs, go);
        write_file_atomic((fsys::path(dir) / (stem + ".glb")).string(), glb.data(), glb.size());
        continue;
      }
      const fsys::path set_dir = fsys::path(dir) / f;
      fsys::create_directories(set_dir);
      const std::vector<ExportFile> files =
          exports.bits == 16 ? export_map_set(planes, f, stem, 16)
                             : export_map_set(pngs, f, stem);
      for (const auto& file : files)
        write_file_atomic((set_dir / file.name).string(), file.bytes.data(), file.bytes.size());
    }
    PngOptions srgb;
    srgb.srgb = true;
    write_png(fsys::path(dir) / "input.png", p.input[0].clamp(0, 1), srgb);
    // capture.json as the server and `flashmat download` write it (proto::capture_json): the
    // capture resource a server would return, without an id (no server made it).
    proto::CaptureResource resource;
    resource.state = proto::CaptureState::kDone;
    resource.created_at = resource.updated_at = proto::format_time(started_ms);
    resource.started_at = resource.created_at;
    resource.finished_at = proto::format_time(now_ms());
    resource.params = params;
    resource.params.name = proto::capture_name_from(fsys::path(photo_path).filename().string());
    resource.photo = capture::summarize(p.photo);
    resource.photo.bytes = static_cast<int64_t>(photo_bytes.size());
    resource.photo.content_type = sniff_content_type(photo_bytes);
    resource.timings = {{"prepare", p.timings.prepare_ms},
                        {"inference", p.timings.inference_ms},
                        {"decode", p.timings.decode_ms},
                        {"total", p.timings.total_ms}};
    if (p.timings.upsample_ms > 0) resource.timings["upsample"] = p.timings.upsample_ms;
    resource.attempts = 1;
    resource.content_sha256 = proto::content_sha256(photo_bytes, params);
    resource.model = predictor->description();
    resource.model_trained = predictor->trained();
    const std::string text =
        proto::capture_json(resource, std::array<double, 2>{height.min_plane_units,
                                                            height.max_plane_units})
            .dump(2) +
        "\n";
    write_file_atomic((fsys::path(dir) / "capture.json").string(), text.data(), text.size());
    out << photo_path << "  done  " << static_cast<int>(p.timings.total_ms) << " ms"
        << (predictor->trained() ? "" : "  (untrained model)") << "  saved to " << dir << "\n";
    return 0;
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
    ParsedArgs args = parse_args(all, capture_values(), capture_flags());
    if (args.positional.size() != 1 || args.value("--output").empty())
      throw UsageError("needs PHOTO and -o DIR");
    return offline_capture(args, std::cout, std::cerr);
  } catch (const UsageError& e) {
    // The same usage text as `flashmat capture --help`: one list of the flags that work.
    std::cerr << "flashmat capture: " << e.what() << "\n" << command_usage("capture");
    return 2;
  }
}
