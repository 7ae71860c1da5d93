// Fake capture engines: the real photo validation (flashmat::prepare_photo) with a stand-in for
// the network, so the service and its tests run without torch or weights. The maps are derived
// from the prepared photo (diffuse = photo, flat normal, constant roughness and specular) and
// rendered with the Lambertian stand-in. Every resource they make says model_trained = false.
//
//   fake       immediate
//   fake-slow  sleeps `delay_ms` per capture (checking for cancellation), to fill queues and
//              to kill the server mid-capture in tests
//   fake-fail  every capture fails with an internal error (tests that internals are not leaked)
#pragma once

#include <memory>
#include <string>

#include "flashmat/server/engine.h"

namespace flashmat::server {

struct FakeEngineOptions {
  std::string name = "fake";  // fake, fake-slow, fake-fail
  int delay_ms = 0;           // per capture (fake-slow)
  int64_t max_pixels = kDefaultMaxPixels;
};

// Throws std::invalid_argument for an unknown name.
std::unique_ptr<CaptureEngine> make_fake_engine(const FakeEngineOptions& options);

}  // namespace flashmat::server
