// The `flashmat` command line: subcommands over ApiClient, batch and loadtest. `run_cli` is
// the whole program minus main, so tests can run it in-process. Exit codes: 0 success, 1 a
// request or capture failed, 2 bad usage.
#pragma once

#include <map>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "flashmat/base/args.h"
#include "flashmat/client/batch.h"  // Exports
#include "flashmat/proto/api.h"

namespace flashmat::client {

using args::ParsedArgs;
using args::UsageError;

// `flashmat capture` runs the network offline, without a server, in the flashmat-capture
// helper next to this executable (which links the core and torch), so that every other
// command starts in milliseconds instead of loading torch. Replaces the process; returns only
// on failure.
int exec_capture_helper(const std::vector<std::string>& args, std::ostream& err);
// The helper runs with glibc's huge pages for large blocks (base/memory.h
// huge_page_environment).

int run_cli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

// The capture parameters in upload, batch and capture options (--fov, --focal-length, --linear,
// --resolution, --symmetries, --refine), through proto's own validation, so the CLI refuses
// what the server would. Throws UsageError with proto's message.
proto::CaptureParams capture_params(const ParsedArgs& a, int max_resolution);

// One phrase for what a capture's refinement did, as the CLI prints it: "refined: kept the
// network's maps", with "(a dielectric finish of roughness R implies a less even diffuse: D
// against N)" when a dielectric was tried and lost, or "refined: dielectric, roughness 0.31".
std::string refinement_text(const proto::RefinementReport& report);

// The options `flashmat capture` takes (shared with flashmat-capture).
const args::ArgSpec& capture_spec();

// --format F,... (proto::export_formats()) and --bits 8|16 (for the PNG sets; it needs
// --format); UsageError for unknown formats and other depths.
Exports exports_arg(const ParsedArgs& a);
std::string cli_usage();
// The usage of one command (the whole usage for an unknown one).
std::string command_usage(const std::string& command);

}  // namespace flashmat::client
