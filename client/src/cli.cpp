#include "flashmat/client/cli.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "flashmat/base/args.h"
#include "flashmat/base/error.h"
#include "flashmat/base/memory.h"
#include "flashmat/client/api_client.h"
#include "flashmat/client/batch.h"
#include "flashmat/client/loadtest.h"

namespace flashmat::client {
namespace {

namespace fsys = std::filesystem;

const std::set<std::string> kConnection = {"--url", "--api-key", "--timeout"};
const std::set<std::string> kParams = {"--fov", "--focal-length", "--resolution", "--symmetries",
                                       "--refine"};

using args::join;

// A command's options; "-o" is "--output" everywhere.
args::ArgSpec spec(std::set<std::string> values, std::set<std::string> switches) {
  return {std::move(values), std::move(switches), {{"-o", "--output"}}, true};
}

ParsedArgs parse(const std::vector<std::string>& rest, std::set<std::string> values,
                 std::set<std::string> switches) {
  return args::parse_args(rest, spec(std::move(values), std::move(switches)));
}

ClientConfig connection(const ParsedArgs& a) {
  ClientConfig c = config_from_env();
  c.url = a.value("--url", c.url);
  c.api_key = a.value("--api-key", c.api_key);
  c.timeout_s = a.number("--timeout", c.timeout_s, 1, 86400);
  return c;
}

// Connection options given before the command (`flashmat --url U upload ...`), in the form
// args::parse_args reads; `args` keeps the command and what follows it.
std::vector<std::string> take_leading_connection(std::vector<std::string>& args) {
  std::vector<std::string> taken;
  size_t i = 0;
  while (i < args.size()) {
    const std::string& a = args[i];
    std::string name = a.substr(0, a.find('='));
    if (!kConnection.count(name)) break;
    taken.push_back(a);
    if (name == a) {  // "--url U": the value is the next argument
      if (i + 1 >= args.size()) throw UsageError(name + " needs a value");
      taken.push_back(args[++i]);
    }
    ++i;
  }
  args.erase(args.begin(), args.begin() + static_cast<std::ptrdiff_t>(i));
  return taken;
}

}  // namespace

Exports exports_arg(const ParsedArgs& a) {
  Exports exports;
  std::vector<std::string>& formats = exports.formats;
  const std::string list = a.value("--format");
  for (size_t start = 0; !list.empty() && start <= list.size();) {
    const size_t end = std::min(list.find(',', start), list.size());
    formats.push_back(list.substr(start, end - start));
    const auto& known = proto::export_formats();
    if (std::find(known.begin(), known.end(), formats.back()) == known.end()) {
      std::string names;
      for (const auto& k : known) names += (names.empty() ? "" : ", ") + k;
      throw UsageError("--format must be one or more of " + names + ", got '" + formats.back() +
                       "'");
    }
    start = end + 1;
  }
  if (a.has("--bits")) {
    if (formats.empty()) throw UsageError("--bits needs --format");
    try {
      exports.bits = proto::parse_export_bits(a.value("--bits"), "");
    } catch (const Error&) {
      throw UsageError("--bits must be 8 or 16, got '" + a.value("--bits") + "'");
    }
  }
  return exports;
}

proto::CaptureParams capture_params(const ParsedArgs& a, int max_resolution) {
  std::vector<std::pair<std::string, std::string>> fields;
  if (!a.value("--fov").empty()) fields.emplace_back("fov_degrees", a.value("--fov"));
  if (!a.value("--focal-length").empty())
    fields.emplace_back("focal_length_35mm", a.value("--focal-length"));
  if (a.flag("--linear")) fields.emplace_back("linear", "true");
  if (a.flag("--tileable")) fields.emplace_back("tileable", "true");
  if (!a.value("--resolution").empty()) fields.emplace_back("resolution", a.value("--resolution"));
  if (!a.value("--symmetries").empty()) fields.emplace_back("symmetries", a.value("--symmetries"));
  if (!a.value("--refine").empty()) fields.emplace_back("refine", a.value("--refine"));
  try {
    return proto::parse_capture_params(fields, max_resolution);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
}

std::string refinement_text(const proto::RefinementReport& r) {
  std::ostringstream s;
  s << "refined: ";
  s << std::fixed << std::setprecision(2);
  if (r.dielectric && r.finish_roughness)
    s << "dielectric, roughness " << *r.finish_roughness;
  else if (r.questioned && r.finish_roughness && r.network_score && r.dielectric_score)
    s << "kept the network's maps (a dielectric finish of roughness " << *r.finish_roughness
      << " implies a less even diffuse: " << std::setprecision(3) << *r.dielectric_score
      << " against " << *r.network_score << ")";
  else
    s << "kept the network's maps";
  return s.str();
}

namespace {

void print_capture(const proto::CaptureResource& c, std::ostream& out) {
  out << c.id << "  " << proto::state_name(c.state);
  if (c.params.name) out << "  " << *c.params.name;
  if (c.timings.count("total"))
    out << "  " << std::fixed << std::setprecision(0) << c.timings.at("total") << " ms";
  if (c.model_trained && !*c.model_trained) out << "  (untrained model)";
  if (c.refinement) out << "  " << refinement_text(*c.refinement);
  if (c.error) out << "  " << proto::problem_slug(c.error->type) << ": " << c.error->detail;
  out << "\n";
}

int cmd_upload(const ParsedArgs& a, std::ostream& out, std::ostream& err) {
  if (a.positional.empty()) throw UsageError("upload needs at least one photo");
  std::string out_dir = a.value("--output");
  bool wait = a.flag("--wait") || !out_dir.empty();
  const Exports exports = exports_arg(a);
  if (!exports.formats.empty() && out_dir.empty()) throw UsageError("upload --format needs -o DIR");
  auto params = capture_params(a, 1 << 14);  // the server knows its own limit
  ApiClient api(connection(a));
  int failures = 0;
  for (const auto& path : a.positional) {
    try {
      auto bytes = read_file(path);
      proto::CaptureParams named = params;
      named.name = proto::capture_name_from(fsys::path(path).filename().string());
      UploadResult up;
      with_retries([&] { up = api.upload(bytes, sniff_content_type(bytes), named, ""); }, {},
                   [&](const ClientError& e, std::chrono::milliseconds d) {
                     err << "flashmat: " << describe(e) << "; retrying in " << d.count() << " ms\n";
                   });
      proto::CaptureResource c = up.capture;
      if (wait)
        c = api.wait(c.id, std::chrono::seconds(a.number("--wait-timeout", 900, 1, 86400)));
      out << path << "  ";
      print_capture(c, out);
      if (c.state == proto::CaptureState::kFailed) {
        ++failures;
        continue;
      }
      if (!out_dir.empty()) {
        std::string dir = (fsys::path(out_dir) / fsys::path(path).stem()).string();
        download_capture(api, c, dir, {}, exports);
        out << "  saved to " << dir << "\n";
      }
    } catch (const ClientError& e) {
      err << "flashmat: " << path << ": " << describe(e) << "\n";
      ++failures;
    } catch (const std::runtime_error& e) {
      err << "flashmat: " << path << ": " << e.what() << "\n";
      ++failures;
    }
  }
  return failures ? 1 : 0;
}

int cmd_status(const ParsedArgs& a, std::ostream& out) {
  if (a.positional.size() != 1) throw UsageError("status needs one capture id");
  ApiClient api(connection(a));
  auto c = a.flag("--wait") ? api.wait(a.positional[0], std::chrono::seconds(900))
                            : api.get(a.positional[0]);
  if (a.flag("--json"))
    out << nlohmann::json(c).dump(2) << "\n";
  else
    print_capture(c, out);
  return c.state == proto::CaptureState::kFailed ? 1 : 0;
}

int cmd_download(const ParsedArgs& a, std::ostream& out) {
  if (a.positional.size() != 1) throw UsageError("download needs one capture id");
  std::string dir = a.value("--output");
  if (dir.empty()) throw UsageError("download needs -o DIR");
  const Exports exports = exports_arg(a);
  ApiClient api(connection(a));
  auto c = api.get(a.positional[0]);
  if (c.state != proto::CaptureState::kDone)
    throw ClientError(409, std::nullopt,
                      "capture " + c.id + " is " + proto::state_name(c.state) + ", not done");
  download_capture(api, c, dir, {}, exports);
  for (const auto& f : exports.formats)
    out << "saved "
        << (fsys::path(dir) / proto::export_file_name(c.id, f, exports.bits_for(f))).string()
        << "\n";
  out << "saved " << c.id << " to " << dir << "\n";
  return 0;
}

int cmd_list(const ParsedArgs& a, std::ostream& out) {
  ApiClient api(connection(a));
  int limit = a.number("--limit", 20, 1, 100);
  std::string cursor;
  do {
    auto page = api.list(limit, cursor);
    for (const auto& c : page.items) print_capture(c, out);
    cursor = page.next_cursor.value_or("");
  } while (a.flag("--all") && !cursor.empty());
  return 0;
}

int cmd_delete(const ParsedArgs& a, std::ostream& out) {
  if (a.positional.empty()) throw UsageError("delete needs a capture id");
  ApiClient api(connection(a));
  for (const auto& id : a.positional) {
    api.remove(id);
    out << "deleted " << id << "\n";
  }
  return 0;
}

int cmd_batch(const ParsedArgs& a, std::ostream& out, std::ostream& err) {
  if (a.positional.size() != 1) throw UsageError("batch needs one input folder");
  BatchOptions o;
  o.input_dir = a.positional[0];
  o.output_dir = a.value("--output");
  if (o.output_dir.empty()) throw UsageError("batch needs -o OUT");
  o.concurrency = a.number("--concurrency", 4, 1, 256);
  o.params = capture_params(a, 1 << 14);  // the server knows its own limit
  o.exports = exports_arg(a);
  o.wait_timeout = std::chrono::seconds(a.number("--wait-timeout", 900, 1, 86400));
  BatchReport r = run_batch(connection(a), o, err);
  out << r.total << " photos: " << r.done << " captured, " << r.skipped << " already done, "
      << r.failed << " failed\n";
  for (const auto& f : r.failures) out << "  FAILED " << f.file << ": " << f.error << "\n";
  return r.failed ? 1 : 0;
}

int cmd_loadtest(const ParsedArgs& a, std::ostream& out) {
  LoadtestOptions o;
  o.concurrency = a.number("--concurrency", 4, 1, 1024);
  o.duration_s = a.number("--duration", 10.0, 0.001, 3600.0);
  o.rate = a.number("--rate", 0.0, 0.0, 1e9);
  o.max_requests = a.number("--max-requests", 100000, 1, 100000000);
  o.photo_path = a.value("--photo");
  o.capture_id = a.value("--capture");
  std::stringstream routes(a.value("--routes"));
  for (std::string route; std::getline(routes, route, ',');)
    if (!route.empty()) o.routes.push_back(route);
  o.unique = a.flag("--unique");
  LoadtestReport r;
  try {
    r = run_loadtest(connection(a), o);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  print_loadtest(r, out);
  return r.requests > 0 && r.errors == r.requests ? 1 : 0;
}

}  // namespace

const args::ArgSpec& capture_spec() {
  static const args::ArgSpec s =
      spec(join({kParams, {"--output", "--model", "--threads", "--format", "--bits"}}),
           {"--linear", "--tileable", "--allow-untrained"});
  return s;
}

namespace {

// One entry per command: its usage lines, every flag it takes (cli_usage, `COMMAND --help`).
struct CommandUsage {
  const char* command;
  const char* text;
};

const std::vector<CommandUsage>& command_usages() {
  static const std::vector<CommandUsage> usages = {
      {"upload",
       "  upload PHOTO... [--wait] [-o DIR [--format F,... [--bits 16]]] [--wait-timeout S]\n"
       "                  [--fov DEG | --focal-length MM]\n"
       "                  [--linear] [--tileable] [--resolution N] [--symmetries 1|2|4|8]\n"
       "                  [--refine N]\n"
       "                                       upload (named by file); with -o wait, download\n"},
      {"status", "  status ID [--wait] [--json]          a capture's state\n"},
      {"download",
       "  download ID -o DIR [--format F,... [--bits 16]]\n"
       "                                       maps, input.png and capture.json; with\n"
       "                                       --format also exports: glb (ID.glb, glTF 2.0),\n"
       "                                       mtlx, unreal, unity, blender (ID-F.zip PNG sets;\n"
       "                                       --bits 16: 16-bit PNGs, ID-F-16bit.zip)\n"},
      {"list", "  list [--limit N] [--all]             your captures, newest first, with names\n"},
      {"delete", "  delete ID...                         delete captures\n"},
      {"batch",
       "  batch DIR -o OUT [--format F,... [--bits 16]] [--concurrency N] [--wait-timeout S]\n"
       "                   [--fov DEG | --focal-length MM]\n"
       "                   [--linear] [--tileable] [--resolution N] [--symmetries 1|2|4|8]\n"
       "                   [--refine N]\n"
       "                                       capture a folder; resumable (OUT/manifest.json)\n"},
      {"capture",
       "  capture PHOTO -o DIR [--format F,... [--bits 16]] [--model FILE] [--allow-untrained]\n"
       "                [--threads N]\n"
       "                [--fov DEG | --focal-length MM] [--linear] [--tileable]\n"
       "                [--resolution N] [--symmetries 1|2|4|8] [--refine N]\n"
       "                                       offline, no server; --refine N: up to N renders\n"
       "                                       (3-64) checking a metal read against a glossy\n"
       "                                       dielectric (experimental, docs/refinement.md)\n"},
      {"loadtest",
       "  loadtest [--concurrency C] [--duration S] [--rate R] [--max-requests N]\n"
       "           [--photo FILE [--unique]] [--capture ID]\n"
       "           [--routes health,list,status,map,upload,capture]\n"},
  };
  return usages;
}

const char* kUsageHead = "usage: flashmat [--url URL] [--api-key KEY] [--timeout S] COMMAND ...\n";
const char* kUsageFoot =
    "Server and key also from FLASHMAT_URL and FLASHMAT_API_KEY; --timeout is per read\n"
    "or write (default 60 s). Connection options may also follow the command.\n"
    "flashmat --version prints the version; flashmat COMMAND --help one command's usage.\n";

bool wants_help(const std::vector<std::string>& args) {
  for (const auto& a : args)
    if (a == "--help" || a == "-h") return true;
  return false;
}

}  // namespace

std::string cli_usage() {
  std::string out = kUsageHead;
  for (const auto& u : command_usages()) out += u.text;
  return out + kUsageFoot;
}

std::string command_usage(const std::string& command) {
  for (const auto& u : command_usages())
    if (command == u.command) return std::string(kUsageHead) + u.text + kUsageFoot;
  return cli_usage();
}

int exec_capture_helper(const std::vector<std::string>& args, std::ostream& err) {
  std::string self(4096, '\0');
  ssize_t n = readlink("/proc/self/exe", self.data(), self.size() - 1);
  std::string helper =
      n > 0 ? (fsys::path(self.substr(0, n)).parent_path() / "flashmat-capture").string()
            : std::string("flashmat-capture");
  if (!fsys::exists(helper)) {
    err << "flashmat: " << helper
        << " is missing (this build has no network); upload to a "
           "server instead\n";
    return 1;
  }
  std::vector<char*> argv = {helper.data()};
  std::vector<std::string> copy = args;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  // Huge pages: a 2048 px capture allocates gigabytes once (docs/benchmarks.md).
  std::vector<std::string> env = huge_page_environment(environ);
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::cout.flush();
  execve(helper.c_str(), argv.data(), envp.data());
  err << "flashmat: cannot run " << helper << ": " << std::strerror(errno) << "\n";
  return 1;
}

int run_cli(const std::vector<std::string>& all_args, std::ostream& out, std::ostream& err) {
  try {
    std::vector<std::string> args = all_args;
    std::vector<std::string> global = take_leading_connection(args);
    if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
      (args.empty() ? err : out) << cli_usage();
      return args.empty() ? 2 : 0;
    }
    if (args[0] == "--version") {
      out << "flashmat " << FLASHMAT_VERSION << "\n";
      return 0;
    }
    const std::string cmd = args[0];
    std::vector<std::string> rest(args.begin() + 1, args.end());
    if (wants_help(rest)) {
      bool known = false;
      for (const auto& u : command_usages()) known = known || cmd == u.command;
      if (!known) throw UsageError("unknown command '" + cmd + "'");
      out << command_usage(cmd);
      return 0;
    }
    // Leading options join the command's own; capture runs offline and has no server to use.
    if (cmd != "capture") rest.insert(rest.begin(), global.begin(), global.end());
    if (cmd == "upload")
      return cmd_upload(
          parse(rest,
                     join({kConnection, kParams, {"--output", "--wait-timeout", "--format", "--bits"}}),
                     {"--wait", "--linear", "--tileable"}),
          out, err);
    if (cmd == "status")
      return cmd_status(parse(rest, kConnection, {"--wait", "--json"}), out);
    if (cmd == "download")
      return cmd_download(
          parse(rest, join({kConnection, {"--output", "--format", "--bits"}}), {}), out);
    if (cmd == "list")
      return cmd_list(parse(rest, join({kConnection, {"--limit"}}), {"--all"}), out);
    if (cmd == "delete") return cmd_delete(parse(rest, kConnection, {}), out);
    if (cmd == "batch")
      return cmd_batch(
          parse(rest,
                     join({kConnection, kParams,
                           {"--output", "--concurrency", "--wait-timeout", "--format", "--bits"}}),
                     {"--linear", "--tileable"}),
          out, err);
    if (cmd == "loadtest")
      return cmd_loadtest(parse(rest,
                                     join({kConnection,
                                           {"--concurrency", "--duration", "--rate",
                                            "--max-requests", "--photo", "--capture", "--routes"}}),
                                     {"--unique"}),
                          out);
    if (cmd == "capture") {
      auto a = args::parse_args(rest, capture_spec());  // usage errors here
      if (a.positional.size() != 1 || a.value("--output").empty())
        throw UsageError("capture needs PHOTO and -o DIR");
      return exec_capture_helper(rest, err);
    }
    throw UsageError("unknown command '" + cmd + "'");
  } catch (const UsageError& e) {
    // The usage of the command that was asked for, when there is one.
    std::string cmd;
    for (const auto& a : all_args)
      if (!a.empty() && a[0] != '-') {
        cmd = a;
        break;
      }
    err << "flashmat: " << e.what() << "\n" << command_usage(cmd);
    return 2;
  } catch (const ClientError& e) {
    err << "flashmat: error: " << describe(e) << "\n";
    return 1;
  } catch (const std::exception& e) {
    err << "flashmat: error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace flashmat::client
