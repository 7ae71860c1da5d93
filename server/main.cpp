// flashmat-server: the capture service's executable. Serves the API (see server_usage()), or
// manages API keys with `keys create|list|revoke`. SIGTERM or SIGINT drains: stop accepting,
// let running captures finish (or requeue them after --drain-timeout), close the database.
// A second signal exits at once; queued and running captures are recovered on the next start.
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <thread>

#include "crypto.h"  // server/src: the `keys` subcommands work on the store directly
#include "flashmat/base/args.h"
#include "flashmat/base/error.h"
#include "flashmat/base/file_io.h"
#include "flashmat/server/fake_engine.h"
#include "flashmat/server/options.h"
#include "flashmat/server/service.h"
#include "flashmat/server/torch_engine.h"
#include "store/store.h"

namespace fs = flashmat::server;

namespace {

const char* env(const char* name) { return std::getenv(name); }

int keys_command(const std::vector<std::string>& args) {
  // keys create NAME [--tenant T] | keys list | keys revoke NAME; --db anywhere.
  const auto parsed =
      flashmat::args::parse_args(args, {{"--db", "--tenant"}, {"--help"}, {{"-h", "--help"}}, true});
  if (parsed.flag("--help")) {
    std::cout << fs::server_usage();
    return 0;
  }
  const std::string db =
      parsed.value("--db", env("FLASHMAT_DB") ? env("FLASHMAT_DB") : "flashmat.db");
  const std::string tenant = parsed.value("--tenant");
  const std::vector<std::string>& rest = parsed.positional;
  auto owned = fs::open_store({db});
  fs::Store& store = *owned;
  if (rest.size() == 2 && rest[0] == "create") {
    std::string token = fs::new_api_token();
    store.create_key(rest[1], tenant.empty() ? rest[1] : tenant, fs::sha256_hex(token));
    std::cout << token << "\n";
    std::cerr << "flashmat-server: key '" << rest[1] << "' created for tenant '"
              << (tenant.empty() ? rest[1] : tenant)
              << "'. The token above is shown only once; the database keeps its hash.\n";
    return 0;
  }
  if (rest.size() == 1 && rest[0] == "list") {
    for (const auto& k : store.list_keys())
      std::cout << k.name << "\ttenant=" << k.tenant
                << "\tcreated=" << fs::format_time(k.created_ms)
                << (k.revoked_ms ? "\trevoked=" + fs::format_time(*k.revoked_ms) : "") << "\n";
    return 0;
  }
  if (rest.size() == 2 && rest[0] == "revoke") {
    if (!store.revoke_key(rest[1])) {
      std::cerr << "flashmat-server: no active key named '" << rest[1] << "'\n";
      return 1;
    }
    std::cerr << "flashmat-server: key '" << rest[1] << "' revoked\n";
    return 0;
  }
  std::cerr << fs::server_usage();
  return 2;
}

std::unique_ptr<fs::CaptureEngine> make_engine(const fs::ServerOptions& o,
                                               [[maybe_unused]] int workers) {
  if (o.engine == "torch") {
#ifdef FLASHMAT_HAS_TORCH_ENGINE
    fs::TorchEngineOptions t;
    t.model_path = o.model_path;
    t.allow_untrained = o.allow_untrained;
    unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    t.threads = o.torch_threads > 0 ? o.torch_threads : std::max(1, int(cores) / workers);
    t.device = o.device;
    t.bf16 = o.bf16;
    t.symmetries = o.symmetries;
    t.max_pixels = o.service.max_pixels;
    return fs::make_torch_engine(t);
#else
    throw std::invalid_argument(
        "this build has no torch engine (core/nn was not built); use --engine fake");
#endif
  }
  fs::FakeEngineOptions f;
  f.name = o.engine;
  f.delay_ms = o.engine == "fake-slow" ? o.fake_delay_ms : 0;
  f.max_pixels = o.service.max_pixels;
  return fs::make_fake_engine(f);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    if (args.size() == 1 && args[0] == "--version") {
      std::cout << "flashmat-server " << FLASHMAT_VERSION << "\n";
      return 0;
    }
    if (!args.empty() && args[0] == "keys")
      return keys_command(std::vector<std::string>(args.begin() + 1, args.end()));
    fs::ServerOptions o = fs::parse_server_options(args, env);
    if (o.help) {
      std::cout << fs::server_usage();
      return 0;
    }

    // Signals go to one watcher thread; block them before any other thread exists.
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGTERM);
    sigaddset(&signals, SIGINT);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    signal(SIGPIPE, SIG_IGN);

    int workers = o.service.workers > 0 ? o.service.workers
                                        : int(std::max(1u, std::thread::hardware_concurrency()));
    auto engine = make_engine(o, workers);
    fs::Service service(o.service, std::move(engine));
    int port = service.bind();
    if (!o.port_file.empty()) {
      // A reader never sees a partial number.
      flashmat::write_file_atomic(o.port_file, std::to_string(port) + "\n");
    }

    std::thread watcher([&service, signals] {
      int sig = 0;
      sigwait(&signals, &sig);
      std::fprintf(stderr, "{\"event\":\"signal\",\"signal\":%d,\"action\":\"drain\"}\n", sig);
      service.stop();
      sigwait(&signals, &sig);
      std::fprintf(stderr, "{\"event\":\"signal\",\"signal\":%d,\"action\":\"exit\"}\n", sig);
      _exit(1);
    });
    watcher.detach();

    bool ok = service.serve();
    service.drain();
    return ok ? 0 : 1;
  } catch (const flashmat::args::UsageError& e) {
    std::cerr << "flashmat-server: " << e.what() << " (see --help)\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "flashmat-server: " << e.what() << "\n";
    return 1;
  }
}
