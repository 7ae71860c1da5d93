#include "flashmat/client/capture_folder.h"

#include <filesystem>
#include <system_error>

#include "flashmat/base/error.h"
#include "flashmat/base/file_io.h"

namespace flashmat::client {
namespace fsys = std::filesystem;

namespace {

void make_dirs(const fsys::path& dir) {
  std::error_code ec;
  fsys::create_directories(dir, ec);
  if (ec || !fsys::is_directory(dir))
    throw Error(ErrorCode::kIoError, "cannot create folder " + dir.string() +
                                         (ec ? ": " + ec.message() : ""));
}

}  // namespace

CaptureFolder::CaptureFolder(std::string dir) : dir_(std::move(dir)) { make_dirs(dir_); }

void CaptureFolder::write_map(const std::string& map, const std::vector<uint8_t>& png) {
  write_file(map + ".png", png);
  if (map == "height")
    height_range_ = proto::height_range_of_png(std::string(png.begin(), png.end()));
}

void CaptureFolder::write_input(const std::vector<uint8_t>& png) { write_file("input.png", png); }

void CaptureFolder::write_file(const std::string& relative, const std::vector<uint8_t>& bytes) {
  const fsys::path path = fsys::path(dir_) / relative;
  if (path.parent_path() != fsys::path(dir_)) make_dirs(path.parent_path());
  write_file_atomic(path.string(), bytes.data(), bytes.size());
}

void CaptureFolder::finish(const proto::CaptureResource& capture) {
  const std::string text = proto::capture_json(capture, height_range_).dump(2) + "\n";
  write_file_atomic((fsys::path(dir_) / "capture.json").string(), text.data(), text.size());
}

}  // namespace flashmat::client
