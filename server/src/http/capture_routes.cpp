// Capture routes: upload, read, list, delete.
#include <algorithm>
#include <cctype>
#include <charconv>

#include "crypto.h"
#include "flashmat/photo/photo.h"
#include "http/service_impl.h"

namespace flashmat::server {
namespace {

std::string media_type(const std::string& content_type) {
  std::string t = content_type.substr(0, content_type.find(';'));
  while (!t.empty() && t.back() == ' ') t.pop_back();
  std::transform(t.begin(), t.end(), t.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return t;
}

bool photo_media_type(const std::string& t) {
  return t == "image/jpeg" || t == "image/jpg" || t == "image/png" || t == "image/heic" ||
         t == "image/heif" || t == "application/octet-stream";
}

struct Upload {
  std::string bytes;
  std::string content_type;
  std::vector<std::pair<std::string, std::string>> fields;  // query + form fields
};

constexpr size_t kMaxFormParts = 16;

// Reads the body through cpp-httplib's reader (it has not been read yet). Framing was checked
// before routing: Content-Length is present (a chunked body was refused by run_route).
Upload read_upload(const httplib::Request& req, httplib::Response& res,
                   const httplib::ContentReader& reader, size_t max_body) {
  std::string length = header(req, "Content-Length");
  if (!length.empty() && std::stoull(length) > max_body) {
    reader([](const char*, size_t) { return true; });  // cpp-httplib discards it
    throw too_large_refusal(length, max_body);
  }

  // The body is read through `reader`, so req.body stays empty: the access log takes the
  // length from here.
  if (!length.empty()) request_context().bytes_in = static_cast<int64_t>(std::stoull(length));
  Upload up;
  for (const auto& [name, value] : req.params) up.fields.emplace_back(name, value);
  if (req.is_multipart_form_data()) {
    std::vector<httplib::MultipartFormData> parts;
    bool ok = reader(
        [&](const httplib::MultipartFormData& part) {
          parts.push_back(part);
          return parts.size() <= kMaxFormParts;
        },
        [&](const char* data, size_t n) {
          parts.back().content.append(data, n);
          return true;
        });
    if (!ok) {
      close_after_response(res);
      throw ApiError("bad-request", "the multipart body is malformed or has more than " +
                                        std::to_string(kMaxFormParts) + " parts");
    }
    bool have_photo = false;
    for (auto& part : parts) {
      if (part.name == "photo") {
        if (have_photo)
          throw ApiError("bad-request", "the form has more than one 'photo' part", "photo");
        have_photo = true;
        up.bytes = std::move(part.content);
        up.content_type = media_type(part.content_type);
        if (!up.content_type.empty() && !photo_media_type(up.content_type))
          throw ApiError("unsupported-media-type", "the 'photo' part is " +
                                                       printable(part.content_type) +
                                                       "; send image/jpeg, image/png or image/heic");
      } else if (part.filename.empty()) {
        up.fields.emplace_back(part.name, part.content);
      } else {
        throw ApiError("bad-request",
                       "unexpected file part '" + printable(part.name) + "'; only 'photo' is read",
                       printable(part.name));
      }
    }
    if (!have_photo) throw ApiError("empty-input", "the form has no 'photo' part", "photo");
    if (up.content_type.empty()) up.content_type = "application/octet-stream";
    return up;
  }

  // Read the body even when it will be refused: the connection stays in step.
  if (!reader([&](const char* data, size_t n) {
        up.bytes.append(data, n);
        return up.bytes.size() <= max_body;
      })) {
    close_after_response(res);
    throw ApiError("bad-request", "the upload ended early or does not match its Content-Length");
  }
  std::string type = media_type(header(req, "Content-Type"));
  if (type.empty())
    throw ApiError("unsupported-media-type",
                   "Content-Type is missing; send image/jpeg, image/png, image/heic or multipart/form-data");
  if (!photo_media_type(type))
    throw ApiError("unsupported-media-type",
                   "Content-Type " + printable(type) +
                       " is not accepted; send image/jpeg, image/png, image/heic or multipart/form-data");
  up.content_type = type;
  return up;
}

std::optional<std::string> idempotency_key(const httplib::Request& req) {
  if (!req.has_header("Idempotency-Key")) return std::nullopt;
  std::string key = header(req, "Idempotency-Key");
  bool ok = !key.empty() && key.size() <= 255;
  for (char c : key) ok = ok && c > 0x20 && c < 0x7f;
  if (!ok)
    throw ApiError("invalid-parameter", "Idempotency-Key must be 1 to 255 visible ASCII characters",
                   "Idempotency-Key");
  return key;
}

std::string cursor_for(int64_t seq) { return "s" + std::to_string(seq); }

int64_t parse_cursor(const std::string& cursor) {
  // from_chars, not stoll: 19 digits can exceed INT64_MAX, and that must be a 400, not a 500.
  int64_t seq = 0;
  const char* end = cursor.data() + cursor.size();
  bool ok = cursor.size() >= 2 && cursor.size() <= 20 && cursor[0] == 's' &&
            cursor.find_first_not_of("0123456789", 1) == std::string::npos;
  if (ok) {
    auto [ptr, ec] = std::from_chars(cursor.data() + 1, end, seq);
    ok = ec == std::errc() && ptr == end;
  }
  if (!ok) throw ApiError("invalid-parameter", "cursor is not one this server returned", "cursor");
  return seq;
}

}  // namespace

void refuse_chunked_upload(httplib::Response& res, const httplib::ContentReader& reader) {
  // How much of the body is read and discarded so the client, still sending, sees the answer.
  constexpr size_t kChunkedDrainBytes = 4u << 20;
  size_t seen = 0;
  bool complete = reader([&](const char*, size_t n) {
    seen += n;
    return seen <= kChunkedDrainBytes;
  });
  if (!complete) close_after_response(res);  // the rest is still on the socket
  throw chunked_body_refusal();
}

proto::CaptureResource Service::Impl::resource(const CaptureRecord& r) const {
  proto::CaptureResource c;
  c.id = r.id;
  c.state = r.state;
  c.created_at = format_time(r.created_ms);
  c.updated_at = format_time(r.updated_ms);
  if (r.started_ms) c.started_at = format_time(*r.started_ms);
  if (r.finished_ms) c.finished_at = format_time(*r.finished_ms);
  c.params = r.params;
  c.photo = r.photo;
  c.timings = r.timings;
  c.attempts = r.attempts;
  c.content_sha256 = r.content_sha256;
  c.model = r.model;
  c.model_trained = r.model_trained;
  c.refinement = r.refinement;
  if (r.state == proto::CaptureState::kFailed) {
    const ProblemDef& def = problem_def(r.error_slug.value_or("processing-failed"));
    proto::Problem p;
    p.type = proto::problem_type(def.slug);
    p.title = def.title;
    p.status = def.status;
    p.detail = r.error_detail.value_or("processing failed");
    p.instance = proto::capture_path(r.id);
    c.error = p;
  }
  c.links = proto::capture_links(r.id, r.state);
  return c;
}

CaptureRecord Service::Impl::find_capture(const std::string& id) {
  RequestContext& ctx = request_context();
  if (!proto::valid_capture_id(id))
    throw ApiError("not-found", "'" + printable(id) + "' is not a capture id");
  ctx.capture = id;
  auto r = store.find(ctx.tenant, id);
  // Another tenant's capture is indistinguishable from a missing one.
  if (!r) throw ApiError("not-found", "no capture " + id);
  return *r;
}

void Service::Impl::pace_refusal() {
  const int limit = std::max(1, config.http_threads * 3 / 4);
  if (pacing.fetch_add(1) < limit)
    std::this_thread::sleep_for(std::chrono::milliseconds(config.queue_full_delay_ms));
  pacing.fetch_sub(1);
}

void Service::Impl::admit_upload() {
  // Before decoding: a refused upload must not cost a full decode, or a flood of them takes
  // the CPU from the workers.
  if (!accepting.load())
    throw ApiError("shutting-down", "the server is shutting down; retry shortly")
        .header("Retry-After", std::to_string(config.retry_after_s));
  if (!queue.try_reserve(store.count_queued())) {
    pace_refusal();
    throw ApiError("queue-full", "the capture queue is full (" + std::to_string(queue.capacity()) +
                                     " waiting); retry later")
        .header("Retry-After", std::to_string(config.retry_after_s));
  }
}

InsertResult Service::Impl::insert_capture(NewCapture n, const std::vector<uint8_t>& photo,
                                           const std::string& content_type) {
  InsertResult inserted;
  try {
    // The decode's memory, from the header; a size over the pixel limit is refused by
    // validate before any pixel is decoded, so it needs none.
    const ImageHeader declared = read_image_header(photo);
    DecodeBudget::Lease lease;
    if (int64_t(declared.width) * declared.height <= config.max_pixels) {
      lease = decode_budget.acquire(DecodeBudget::estimate(declared.width, declared.height),
                                    std::chrono::milliseconds(config.decode_wait_ms));
      if (!lease)
        throw ApiError("overloaded", "too many large photos are being decoded; retry later")
            .header("Retry-After", std::to_string(config.retry_after_s));
    }
    n.photo = engine->validate(photo, n.params);
    lease = {};
    n.photo.bytes = static_cast<int64_t>(photo.size());
    n.photo.content_type = content_type;
    n.photo_bytes = &photo;
    n.id = new_capture_id();  // can throw (no randomness): inside, so the slot goes back
    inserted = store.insert(n);
  } catch (...) {
    queue.cancel_reservation();
    throw;
  }
  if (inserted.outcome == InsertOutcome::kCreated) {
    queue.commit_reservation();  // durable first, then a worker is woken
  } else {
    queue.cancel_reservation();
  }
  return inserted;
}

void Service::Impl::create_capture(const httplib::Request& req, httplib::Response& res,
                                   const httplib::ContentReader& reader) {
  RequestContext& ctx = request_context();
  Upload up = read_upload(req, res, reader, config.max_body_bytes);
  if (up.bytes.empty()) throw ApiError("empty-input", "the upload has no photo bytes");
  NewCapture n;
  n.params = proto::parse_capture_params(up.fields, config.max_resolution);
  n.idempotency_key = idempotency_key(req);
  n.tenant = ctx.tenant;
  std::vector<uint8_t> photo(up.bytes.begin(), up.bytes.end());
  up.bytes.clear();
  up.bytes.shrink_to_fit();
  n.content_sha256 = proto::content_sha256(photo, n.params);

  InsertResult r = store.find_existing(ctx.tenant, n.idempotency_key, n.content_sha256);
  if (r.outcome == InsertOutcome::kCreated) {  // nothing stored yet: new work
    admit_upload();
    r = insert_capture(std::move(n), photo, up.content_type);
  }
  if (r.outcome == InsertOutcome::kKeyConflict)
    throw ApiError("idempotency-key-reused",
                   "this Idempotency-Key was used for a different photo or "
                   "parameters; use a new key for a new request",
                   "Idempotency-Key");
  const CaptureRecord& c = *r.capture;
  ctx.capture = c.id;
  res.set_header("Location", proto::capture_path(c.id));
  if (r.outcome == InsertOutcome::kReplayed) res.set_header("Idempotent-Replayed", "true");
  // A duplicate upload is not new work: 200 with the capture that has it.
  send_json(res, r.outcome == InsertOutcome::kDuplicate ? 200 : 202, resource(c));
}

void Service::Impl::list_captures(const httplib::Request& req, httplib::Response& res) {
  check_query(req, {"limit", "cursor"});
  int limit = proto::kDefaultListLimit;
  if (req.has_param("limit")) {
    std::string text = req.get_param_value("limit");
    if (text.empty() || text.size() > 4 ||
        text.find_first_not_of("0123456789") != std::string::npos || std::stoi(text) < 1 ||
        std::stoi(text) > proto::kMaxListLimit)
      throw ApiError("invalid-parameter",
                     "limit must be 1 to " + std::to_string(proto::kMaxListLimit), "limit");
    limit = std::stoi(text);
  }
  int64_t before = req.has_param("cursor") ? parse_cursor(req.get_param_value("cursor")) : 0;
  // One extra row tells whether there is a next page.
  auto rows = store.list(request_context().tenant, limit + 1, before);
  proto::CaptureList list;
  for (size_t i = 0; i < rows.size() && i < static_cast<size_t>(limit); ++i)
    list.items.push_back(resource(rows[i]));
  if (rows.size() > static_cast<size_t>(limit)) list.next_cursor = cursor_for(rows[limit - 1].seq);
  res.set_header("Cache-Control", "no-store");
  send_json(res, 200, list);
}

// Paths from proto's own path functions, with the OpenAPI placeholders as their arguments.
void Service::Impl::register_capture_routes() {
  route_with_reader(proto::captures_path(), true,
                    [this](const httplib::Request& req, httplib::Response& res, const PathParams&,
                           const httplib::ContentReader& reader) {
                      create_capture(req, res, reader);
                    });
  route("GET", proto::captures_path(), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams&) {
          list_captures(req, res);
        });
  route("GET", proto::capture_path("{id}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          check_query(req, {});
          CaptureRecord r = find_capture(p.at(0));
          res.set_header("Cache-Control", "no-store");
          send_json(res, 200, resource(r));
        });
  route("DELETE", proto::capture_path("{id}"), true,
        [this](const httplib::Request& req, httplib::Response& res, const PathParams& p) {
          check_query(req, {});
          find_capture(p.at(0));
          if (!store.remove(request_context().tenant, p.at(0)))
            throw ApiError("not-found", "no capture " + p.at(0));
          outputs.forget_capture(p.at(0));
          res.status = 204;
        });
}

}  // namespace flashmat::server
