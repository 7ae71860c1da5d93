// The service's structured log: one JSON object per event, written by a sink the embedder
// chooses (stderr_log_sink in service.h writes one line each). Sinks are called from any
// thread and must be thread-safe.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>

namespace flashmat::server {

using LogSink = std::function<void(const nlohmann::json& event)>;

}  // namespace flashmat::server
