#include "flashmat/client/batch.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>

#include "flashmat/base/file_io.h"
#include "flashmat/base/progress.h"
#include "flashmat/client/capture_folder.h"

namespace flashmat::client {
namespace {

namespace fsys = std::filesystem;
using nlohmann::json;

// OUT/manifest.json, rewritten atomically after every change.
class Manifest {
 public:
  explicit Manifest(std::string path) : path_(std::move(path)) {
    if (fsys::exists(path_)) {
      try {
        auto bytes = read_file(path_);
        data_ = json::parse(bytes.begin(), bytes.end());
      } catch (const std::exception& e) {
        throw std::runtime_error("cannot read manifest " + path_ + ": " + e.what() +
                                 " (move it away to start over)");
      }
    }
    if (!data_.is_object() || !data_.contains("items"))
      data_ = {{"version", 1}, {"items", json::object()}};
  }

  json get(const std::string& file) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& items = data_["items"];
    return items.contains(file) ? items[file] : json::object();
  }

  void set(const std::string& file, const json& entry) {
    std::lock_guard<std::mutex> lock(mutex_);
    data_["items"][file] = entry;
    std::string text = data_.dump(2);
    write_file_atomic(path_, text.data(), text.size());
  }

 private:
  std::string path_;
  std::mutex mutex_;  // guards data_ and the file
  json data_;
};

bool outputs_present(const std::string& dir) {
  for (const auto& m : proto::map_names())
    if (!fsys::exists(fsys::path(dir) / (m + ".png"))) return false;
  return fsys::exists(fsys::path(dir) / "capture.json");
}

}  // namespace

std::vector<std::string> list_photos(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  fsys::directory_iterator it(dir, ec);
  if (ec) throw std::runtime_error("cannot list " + dir + ": " + ec.message());
  for (const auto& entry : it) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".heic" || ext == ".heif")
      out.push_back(entry.path().filename().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

void download_capture(ApiClient& api, const proto::CaptureResource& c, const std::string& dir,
                      const RetryPolicy& retry, const Exports& exports) {
  CaptureFolder folder(dir);
  auto fetch = [&](const std::string& path) {
    std::vector<uint8_t> bytes;
    with_retries([&] { bytes = api.fetch(path); }, retry);
    return bytes;
  };
  for (const auto& m : proto::map_names()) folder.write_map(m, fetch(proto::map_path(c.id, m)));
  for (const auto& m : proto::derived_map_names())
    folder.write_map(m, fetch(proto::map_path(c.id, m)));
  folder.write_input(fetch(proto::input_path(c.id)));
  for (const auto& f : exports.formats)
    folder.write_file(proto::export_file_name(c.id, f, exports.bits_for(f)),
                      fetch(proto::export_path(c.id, f, exports.bits_for(f))));
  folder.finish(c);
}

namespace {

// Output folder per photo: its stem, or its full name when two photos share a stem.
std::vector<std::string> output_names(const std::vector<std::string>& files) {
  std::vector<std::string> names;
  for (const auto& f : files) {
    const std::string stem = fsys::path(f).stem().string();
    const bool shared = std::count_if(files.begin(), files.end(), [&](const std::string& g) {
                          return fsys::path(g).stem().string() == stem;
                        }) > 1;
    names.push_back(shared ? f : stem);
  }
  return names;
}

enum class PhotoOutcome { kDone, kSkipped };

// One photo of a batch, resumable through the manifest: skipped when its outputs are there,
// else its capture found again or uploaded, waited for and downloaded. Throws on failure.
class PhotoJob {
 public:
  PhotoJob(ApiClient& api, const BatchOptions& o, Manifest& manifest, std::string file,
           std::string out_name)
      : api_(api), o_(o), manifest_(manifest), file_(std::move(file)),
        out_name_(std::move(out_name)),
        out_dir_((fsys::path(o.output_dir) / out_name_).string()) {}

  PhotoOutcome run() {
    bytes_ = read_file((fsys::path(o_.input_dir) / file_).string());
    // The server's content hash: a photo it would deduplicate is one the manifest knows.
    sha_ = proto::content_sha256(bytes_, o_.params);
    entry_ = manifest_.get(file_);
    if (entry_.value("sha256", "") != sha_) entry_ = json{{"sha256", sha_}};
    if (entry_.value("state", "") == "done" && outputs_present(out_dir_))
      return PhotoOutcome::kSkipped;
    const std::string id = capture_id();
    proto::CaptureResource c = api_.wait(id, o_.wait_timeout);
    if (c.state == proto::CaptureState::kFailed) {
      entry_["state"] = "failed";
      entry_["error"] = c.error ? c.error->detail : "failed";
      manifest_.set(file_, entry_);
      throw std::runtime_error(
          "capture " + id + " failed: " +
          (c.error ? c.error->detail + " (" + proto::problem_slug(c.error->type) + ")"
                   : std::string("unknown error")));
    }
    download_capture(api_, c, out_dir_, o_.retry, o_.exports);
    entry_["state"] = "done";
    entry_["output"] = out_name_;
    entry_.erase("error");
    manifest_.set(file_, entry_);
    return PhotoOutcome::kDone;
  }

 private:
  // The manifest's capture while the server still has it, else a new upload.
  std::string capture_id() {
    std::string id = entry_.value("capture", "");
    // A failed capture stays failed on the server: a rerun uploads the photo again, under a
    // new key (the old one would replay the failure). The server never deduplicates onto
    // failures.
    if (entry_.value("state", "") == "failed") {
      entry_["attempt"] = entry_.value("attempt", 1) + 1;
      id.clear();
    }
    if (!id.empty()) {
      try {
        api_.get(id);
        return id;
      } catch (const ClientError& e) {
        if (e.status() != 404) throw;  // 404: deleted on the server, upload again
      }
    }
    // The first attempt keeps the original key, so manifests from older runs still replay.
    const int attempt = entry_.value("attempt", 1);
    std::string key = "batch-" + sha_.substr(0, 40);
    if (attempt > 1) key += "-" + std::to_string(attempt);
    // Named by its path in the folder; the name is a label outside the digest and the key.
    proto::CaptureParams named = o_.params;
    named.name = proto::capture_name_from(file_);
    UploadResult up;
    with_retries([&] { up = api_.upload(bytes_, sniff_content_type(bytes_), named, key); },
                 o_.retry);
    entry_["capture"] = up.capture.id;
    entry_["state"] = "uploaded";
    manifest_.set(file_, entry_);
    return up.capture.id;
  }

  ApiClient& api_;
  const BatchOptions& o_;
  Manifest& manifest_;
  const std::string file_, out_name_, out_dir_;
  std::vector<uint8_t> bytes_;
  std::string sha_;
  json entry_;
};

}  // namespace

BatchReport run_batch(const ClientConfig& config, const BatchOptions& o, std::ostream& progress) {
  ApiClient check_url(config);  // throws for a malformed URL before any thread starts
  const std::vector<std::string> files = list_photos(o.input_dir);
  const std::vector<std::string> out_names = output_names(files);
  fsys::create_directories(o.output_dir);
  Manifest manifest((fsys::path(o.output_dir) / "manifest.json").string());

  BatchReport report;
  report.total = static_cast<int>(files.size());
  std::mutex report_mutex;
  ProgressBar::Options bar_options{"batch", "photos"};
  bar_options.interactive = o.progress_interactive;
  bar_options.count_failures = true;
  ProgressBar bar(report.total, progress, bar_options);
  std::atomic<size_t> next{0};

  auto worker = [&] {
    ApiClient api(config);
    for (size_t i = next++; i < files.size(); i = next++) {
      PhotoOutcome outcome = PhotoOutcome::kDone;
      std::string error;
      try {
        outcome = PhotoJob(api, o, manifest, files[i], out_names[i]).run();
      } catch (const ClientError& e) {
        error = describe(e);
      } catch (const std::exception& e) {
        error = e.what();
      }
      {
        std::lock_guard<std::mutex> lock(report_mutex);
        if (!error.empty()) {
          ++report.failed;
          report.failures.push_back({files[i], error});
        } else if (outcome == PhotoOutcome::kSkipped) {
          ++report.skipped;
        } else {
          ++report.done;
        }
      }
      bar.add(1, error.empty() ? 0 : 1);
    }
  };
  std::vector<std::thread> threads;
  const int n = std::max(1, std::min<int>(o.concurrency, std::max<int>(1, report.total)));
  for (int t = 0; t < n; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  bar.finish();
  std::sort(report.failures.begin(), report.failures.end(),
            [](const BatchFailure& a, const BatchFailure& b) { return a.file < b.file; });
  return report;
}

}  // namespace flashmat::client
