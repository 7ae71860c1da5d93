// `flashmat batch DIR -o OUT`: captures every photo of a folder through the server, with N
// uploads in flight, and downloads the results to OUT/<name>/. Resumable: OUT/manifest.json
// records each photo's hash, capture id and state after every step, so a second run skips what
// is done and picks up captures already uploaded. Uploads carry an Idempotency-Key derived from
// the photo and parameters, so a retried upload never makes a second capture.
#pragma once

#include <chrono>
#include <ostream>
#include <string>
#include <vector>

#include "flashmat/client/api_client.h"

namespace flashmat::client {

// Exports saved beside a capture's maps (--format F,... [--bits 16]): glb is always 8-bit, the
// PNG sets `bits` deep.
struct Exports {
  std::vector<std::string> formats;
  int bits = proto::kDefaultExportBits;
  int bits_for(const std::string& format) const { return format == "glb" ? 8 : bits; }
};

struct BatchOptions {
  std::string input_dir;
  std::string output_dir;
  int concurrency = 4;
  proto::CaptureParams params;
  Exports exports;  // saved beside each capture's maps
  std::chrono::seconds wait_timeout{900};  // per capture, from upload to done
  // Patient: a full queue (503 + Retry-After) is normal while a large batch runs.
  RetryPolicy retry{20, std::chrono::milliseconds(250), std::chrono::milliseconds(20000)};
  int progress_interactive = -1;  // ProgressBar's flag
};

struct BatchFailure {
  std::string file;
  std::string error;
};

struct BatchReport {
  int total = 0;
  int done = 0;     // finished now
  int skipped = 0;  // already done by an earlier run
  int failed = 0;
  std::vector<BatchFailure> failures;
};

// Image files (.jpg, .jpeg, .png, any case) directly in `dir`, sorted by name.
std::vector<std::string> list_photos(const std::string& dir);

// Throws ClientError / std::runtime_error only for setup problems (unreadable folder); a
// failing photo is recorded in the report and the manifest.
BatchReport run_batch(const ClientConfig& config, const BatchOptions& options,
                      std::ostream& progress);

// Writes the four maps, height, AO, input.png, the exports in `exports` (ID.glb, ID-F.zip,
// ID-F-16bit.zip) and last capture.json (its presence means the folder is complete) into `dir`.
void download_capture(ApiClient& api, const proto::CaptureResource& capture, const std::string& dir,
                      const RetryPolicy& retry = {}, const Exports& exports = {});

}  // namespace flashmat::client
