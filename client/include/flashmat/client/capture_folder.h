// A capture's folder on disk, as both `flashmat download`/`batch` (from a server) and
// `flashmat capture` (offline) write it: the four maps, height and AO (proto's names plus
// ".png"), input.png, any exports, and last capture.json, whose presence means the folder is
// complete. One writer, so the two ways of capturing leave the same maps and capture.json
// (exports differ by design: a download saves the server's ID.glb and ID-FORMAT.zip files,
// an offline capture STEM.glb and each PNG set unpacked in FORMAT/).
//
// Contract: not thread-safe (one writer per folder); every write is atomic (base/file_io.h),
// so a reader sees a file whole or not at all. Throws flashmat::Error (kIoError) when a
// file cannot be written.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "flashmat/proto/api.h"

namespace flashmat::client {

class CaptureFolder {
 public:
  // Creates `dir` (and its parents) when missing.
  explicit CaptureFolder(std::string dir);

  const std::string& dir() const { return dir_; }

  // A map, "normal" ... "specular" or the derived "height" and "ao", as MAP.png. The height
  // PNG's recorded range goes into capture.json.
  void write_map(const std::string& map, const std::vector<uint8_t>& png);
  void write_input(const std::vector<uint8_t>& png);  // input.png
  // Any other file, at `relative` inside the folder (parent folders are made).
  void write_file(const std::string& relative, const std::vector<uint8_t>& bytes);

  // capture.json for `capture` (proto::capture_json), written last.
  void finish(const proto::CaptureResource& capture);

 private:
  std::string dir_;
  std::optional<std::array<double, 2>> height_range_;
};

}  // namespace flashmat::client
