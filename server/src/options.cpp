#include "flashmat/server/options.h"

#include <algorithm>
#include <stdexcept>

#include "flashmat/base/args.h"

#include "http/cors.h"

namespace flashmat::server {
namespace {

enum class Kind { kFlag, kString, kInt };

struct Option {
  const char* flag;
  const char* env;
  Kind kind;
  std::string help;
  std::function<void(ServerOptions&, const std::string&)> set;
};

int64_t to_int(const std::string& what, const std::string& text, int64_t lo, int64_t hi) {
  return args::parse_number<int64_t>(what, text, lo, hi);
}

bool to_bool(const std::string& what, const std::string& text) {
  return args::parse_switch(what, text);
}

// Runs an option's setter; the setters' own refusals become usage errors.
void apply(const Option& opt, ServerOptions& o, const std::string& value) {
  try {
    opt.set(o, value);
  } catch (const std::invalid_argument& e) {
    throw args::UsageError(e.what());
  }
}

const std::vector<Option>& options() {
  using O = ServerOptions;
  using S = const std::string&;
  static const std::vector<Option> list = {
      {"--host", "FLASHMAT_HOST", Kind::kString, "address to listen on (127.0.0.1)",
       [](O& o, S v) { o.service.host = v; }},
      {"--port", "FLASHMAT_PORT", Kind::kInt, "port, 0 for any free one (8080)",
       [](O& o, S v) { o.service.port = int(to_int("--port", v, 0, 65535)); }},
      {"--db", "FLASHMAT_DB", Kind::kString,
       "SQLite database file, or a postgresql:// URL shared by several servers (flashmat.db)",
       [](O& o, S v) {
         if (v.empty()) throw std::invalid_argument("--db must name a file or a postgresql:// URL");
         o.service.db_path = v;
       }},
      {"--output-cache-mb", "FLASHMAT_OUTPUT_CACHE_MB", Kind::kInt,
       "memory for recently served maps and previews, MB (64)",
       [](O& o, S v) {
         o.service.output_cache_bytes = size_t(to_int("--output-cache-mb", v, 0, 1 << 16)) << 20;
       }},
      {"--db-connections", "FLASHMAT_DB_CONNECTIONS", Kind::kInt,
       "database connections this server may hold; more requests wait for one (0: 16 on "
       "PostgreSQL, one per thread on SQLite)",
       [](O& o, S v) { o.service.db_connections = int(to_int("--db-connections", v, 0, 1000)); }},
      {"--role", "FLASHMAT_ROLE", Kind::kString,
       "all, api (uploads and downloads, no workers) or worker (works the queue; health "
       "endpoints only) (all)",
       [](O& o, S v) {
         if (v == "all") o.service.role = Role::kAll;
         else if (v == "api") o.service.role = Role::kApi;
         else if (v == "worker") o.service.role = Role::kWorker;
         else throw std::invalid_argument("--role must be all, api or worker, got '" + v + "'");
       }},
      {"--lease-ms", "FLASHMAT_LEASE_MS", Kind::kInt,
       "a worker's hold on a capture, renewed while it works; a dead worker's capture runs "
       "again after this (30000)",
       [](O& o, S v) { o.service.lease_ms = to_int("--lease-ms", v, 500, 3600000); }},
      {"--poll-ms", "FLASHMAT_POLL_MS", Kind::kInt,
       "how often idle workers look for captures uploaded through other servers (500)",
       [](O& o, S v) { o.service.poll_ms = int(to_int("--poll-ms", v, 10, 60000)); }},
      {"--workers", "FLASHMAT_WORKERS", Kind::kInt, "inference workers, 0 = one per core (0)",
       [](O& o, S v) { o.service.workers = int(to_int("--workers", v, 0, 256)); }},
      {"--queue", "FLASHMAT_QUEUE", Kind::kInt, "queued captures before 503 (64)",
       [](O& o, S v) { o.service.queue_capacity = size_t(to_int("--queue", v, 1, 100000)); }},
      {"--max-body-bytes", "FLASHMAT_MAX_BODY_BYTES", Kind::kInt, "largest upload (26214400)",
       [](O& o, S v) {
         o.service.max_body_bytes = size_t(to_int("--max-body-bytes", v, 1024, 1LL << 32));
       }},
      {"--db-max-mb", "FLASHMAT_DB_MAX_MB", Kind::kInt,
       "cap on the database file in MB, 507 beyond (0: the disk's size)",
       [](O& o, S v) { o.service.db_max_bytes = to_int("--db-max-mb", v, 0, 1LL << 24) << 20; }},
      {"--max-pixels", "FLASHMAT_MAX_PIXELS", Kind::kInt,
       "largest photo, pixels (" + std::to_string(kDefaultMaxPixels) + ")",
       [](O& o, S v) { o.service.max_pixels = to_int("--max-pixels", v, 1, 1LL << 32); }},
      {"--decode-budget-mb", "FLASHMAT_DECODE_BUDGET_MB", Kind::kInt,
       "memory for photo decodes at upload, MB; more uploads wait (2048)",
       [](O& o, S v) {
         o.service.decode_budget_bytes = to_int("--decode-budget-mb", v, 64, 1LL << 20) << 20;
       }},
      {"--max-resolution", "FLASHMAT_MAX_RESOLUTION", Kind::kInt,
       "largest 'resolution' parameter (2048)",
       [](O& o, S v) {
         o.service.max_resolution =
             int(to_int("--max-resolution", v, 256, proto::kDefaultMaxResolution));
       }},
      {"--http-threads", "FLASHMAT_HTTP_THREADS", Kind::kInt,
       "HTTP threads; one per open keep-alive connection (64)",
       [](O& o, S v) { o.service.http_threads = int(to_int("--http-threads", v, 1, 1024)); }},
      {"--header-timeout", "FLASHMAT_HEADER_TIMEOUT", Kind::kInt,
       "total time for a request's headers, s (10)",
       [](O& o, S v) { o.service.header_timeout_s = int(to_int("--header-timeout", v, 1, 600)); }},
      {"--min-body-rate", "FLASHMAT_MIN_BODY_RATE", Kind::kInt,
       "slowest accepted upload, bytes/s averaged (8192)",
       [](O& o, S v) { o.service.min_body_rate = int(to_int("--min-body-rate", v, 1, 1 << 30)); }},
      {"--read-timeout", "FLASHMAT_READ_TIMEOUT", Kind::kInt, "socket read timeout, s (10)",
       [](O& o, S v) { o.service.read_timeout_s = int(to_int("--read-timeout", v, 1, 600)); }},
      {"--write-timeout", "FLASHMAT_WRITE_TIMEOUT", Kind::kInt, "socket write timeout, s (10)",
       [](O& o, S v) { o.service.write_timeout_s = int(to_int("--write-timeout", v, 1, 600)); }},
      {"--cors-origins", "FLASHMAT_CORS_ORIGINS", Kind::kString,
       "origins whose pages may call the API, comma-separated, or * (none: CORS off)",
       [](O& o, S v) {
         try {
           o.service.cors_origins = parse_cors_origins(v);
         } catch (const std::invalid_argument& e) {
           throw std::invalid_argument(std::string("--cors-origins: ") + e.what());
         }
       }},
      {"--auth", "FLASHMAT_AUTH", Kind::kString,
       "auto (keys once one has been created, even if revoked), keys, none (auto)",
       [](O& o, S v) { o.service.auth = parse_auth_mode(v); }},
      {"--force-insecure-bind", "FLASHMAT_FORCE_INSECURE_BIND", Kind::kFlag,
       "allow a non-loopback address without API keys",
       [](O& o, S v) { o.service.force_insecure_bind = to_bool("--force-insecure-bind", v); }},
      {"--queue-full-delay", "FLASHMAT_QUEUE_FULL_DELAY", Kind::kInt,
       "delay before a queue-full refusal is answered, ms (250)",
       [](O& o, S v) { o.service.queue_full_delay_ms = int(to_int("--queue-full-delay", v, 0, 10000)); }},
      {"--retry-after", "FLASHMAT_RETRY_AFTER", Kind::kInt, "Retry-After on 503, s (5)",
       [](O& o, S v) { o.service.retry_after_s = int(to_int("--retry-after", v, 1, 3600)); }},
      {"--max-attempts", "FLASHMAT_MAX_ATTEMPTS", Kind::kInt,
       "starts after which a capture that keeps stopping its worker fails (3)",
       [](O& o, S v) { o.service.max_attempts = int(to_int("--max-attempts", v, 1, 100)); }},
      {"--max-large-captures", "FLASHMAT_MAX_LARGE_CAPTURES", Kind::kInt,
       "captures of 1024 px and more running at once in this process (1)",
       [](O& o, S v) {
         o.service.max_large_captures = int(to_int("--max-large-captures", v, 1, 64));
       }},
      {"--drain-timeout", "FLASHMAT_DRAIN_TIMEOUT", Kind::kInt,
       "on SIGTERM, wait this long for running captures, ms (30000)",
       [](O& o, S v) {
         o.service.drain_timeout_ms = int(to_int("--drain-timeout", v, 0, 3600000));
       }},
      {"--engine", "FLASHMAT_ENGINE", Kind::kString,
       "torch, or fake / fake-slow / fake-fail for tests (torch)", [](O& o, S v) { o.engine = v; }},
      {"--fake-delay-ms", "FLASHMAT_FAKE_DELAY_MS", Kind::kInt, "fake-slow: ms per capture",
       [](O& o, S v) { o.fake_delay_ms = int(to_int("--fake-delay-ms", v, 0, 600000)); }},
      {"--model", "FLASHMAT_MODEL", Kind::kString, "weights file (the default model)",
       [](O& o, S v) { o.model_path = v; }},
      {"--allow-untrained", "FLASHMAT_ALLOW_UNTRAINED", Kind::kFlag,
       "run an untrained network when no weights exist (reported in /readyz)",
       [](O& o, S v) { o.allow_untrained = to_bool("--allow-untrained", v); }},
      {"--threads", "FLASHMAT_THREADS", Kind::kInt, "torch intra-op threads, 0 = cores/workers",
       [](O& o, S v) { o.torch_threads = int(to_int("--threads", v, 0, 256)); }},
      {"--device", "FLASHMAT_DEVICE", Kind::kString, "cpu or cuda (cpu)",
       [](O& o, S v) { o.device = v; }},
      {"--no-bf16", "FLASHMAT_NO_BF16", Kind::kFlag, "run inference in float32",
       [](O& o, S v) { o.bf16 = !to_bool("--no-bf16", v); }},
      {"--symmetries", "FLASHMAT_SYMMETRIES", Kind::kInt,
       "average 1, 2, 4 or 8 passes over turned/mirrored photos: better maps, that many times "
       "the inference time (2)",
       [](O& o, S v) {
         o.symmetries = int(to_int("--symmetries", v, 1, 8));
         if (!valid_symmetries(o.symmetries)) {
           throw std::invalid_argument("--symmetries must be 1, 2, 4 or 8, got " + v);
         }
       }},
      {"--port-file", "FLASHMAT_PORT_FILE", Kind::kString, "write the bound port to this file",
       [](O& o, S v) { o.port_file = v; }},
  };
  return list;
}

}  // namespace

AuthMode parse_auth_mode(const std::string& text) {
  if (text == "auto") return AuthMode::kAuto;
  if (text == "keys") return AuthMode::kKeys;
  if (text == "none") return AuthMode::kNone;
  throw std::invalid_argument("--auth must be auto, keys or none, got '" + text + "'");
}

ServerOptions parse_server_options(const std::vector<std::string>& args, const GetEnv& getenv) {
  ServerOptions o;
  args::ArgSpec spec{{}, {"--help"}, {{"-h", "--help"}}, false};
  for (const auto& opt : options()) {
    (opt.kind == Kind::kFlag ? spec.switches : spec.values).insert(opt.flag);
    const char* v = getenv(opt.env);
    if (!v) continue;
    try {
      apply(opt, o, v);
    } catch (const args::UsageError& e) {
      throw args::UsageError(std::string(opt.env) + " (the environment's " + opt.flag +
                             "): " + e.what());
    }
  }
  const args::ParsedArgs parsed = args::parse_args(args, spec);
  o.help = parsed.flag("--help");
  for (const auto& opt : options()) {
    if (auto v = parsed.values.find(opt.flag); v != parsed.values.end()) apply(opt, o, v->second);
    if (auto v = parsed.switches.find(opt.flag); v != parsed.switches.end())
      apply(opt, o, v->second ? "true" : "false");
  }
  return o;
}

std::string server_usage() {
  std::string out =
      "usage: flashmat-server [options]          serve the capture API\n"
      "       flashmat-server keys create NAME [--tenant T] [--db FILE]\n"
      "       flashmat-server keys list|revoke NAME [--db FILE]\n"
      "       flashmat-server --version\n\n"
      "options (each also read from the environment variable shown):\n";
  for (const auto& opt : options()) {
    std::string line = std::string("  ") + opt.flag + (opt.kind == Kind::kFlag ? "" : " V");
    line.resize(26, ' ');
    line += opt.help;
    line.resize(std::max<size_t>(line.size(), 86), ' ');
    out += line.substr(0, line.find_last_not_of(' ') + 1) + "  [" + opt.env + "]\n";
  }
  return out;
}

}  // namespace flashmat::server
