// flashmat-server's configuration: command-line flags, each with an environment variable
// (flags win), into a ServiceConfig plus the engine's settings. `server_usage()` lists them.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "flashmat/base/symmetries.h"
#include "flashmat/server/service.h"

namespace flashmat::server {

struct ServerOptions {
  ServiceConfig service;
  std::string engine = "torch";  // torch, fake, fake-slow, fake-fail
  int fake_delay_ms = 2000;      // fake-slow: per capture
  std::string model_path;        // empty: the default model
  bool allow_untrained = false;  // no weights: run an untrained network (and say so)
  int torch_threads = 0;         // intra-op threads; 0: cores / workers
  std::string device = "cpu";
  bool bf16 = true;
  int symmetries = kDefaultSymmetries;  // passes averaged over turned photos: 1, 2, 4 or 8
  std::string port_file;                // write the bound port here (useful with --port 0)
  bool help = false;
};

using GetEnv = std::function<const char*(const char*)>;

// Throws args::UsageError (base/args.h) with a message naming the flag or variable; an
// environment variable's bad value is refused too, not ignored.
ServerOptions parse_server_options(const std::vector<std::string>& args, const GetEnv& getenv);
std::string server_usage();

// Parses "auto", "keys", "none".
AuthMode parse_auth_mode(const std::string& text);

}  // namespace flashmat::server
