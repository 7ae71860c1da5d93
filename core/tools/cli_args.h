// Command-line handling shared by the flashmat-* tools, on base's argument reader (args.h):
// one place decides how a bad argument is reported (the message, the tool's usage text, exit
// status 2) and how --help and --version are answered (on stdout, exit status 0). Includers
// are built with FLASHMAT_VERSION defined (flashmat_stamp_version in
// cmake/FlashmatTargets.cmake).
#pragma once

#include <algorithm>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "flashmat/base/args.h"
#include "flashmat/base/error.h"

namespace flashmat::cli {

struct Tool {
  const char* name;   // "flashmat-train"
  const char* usage;  // the full usage text

  [[noreturn]] void fail(const std::string& message) const {
    std::cerr << name << ": " << message << "\n\n" << usage;
    std::exit(2);
  }

  // Reads argv against `spec` and hands the result to `read`, which fills the tool's own
  // options. --help, -h and --version anywhere are answered at once; a usage error or a
  // flashmat::Error from `read` (an unknown enum name, say) ends the tool through fail().
  template <typename Read>
  auto parse(int argc, char** argv, const args::ArgSpec& spec, Read&& read) const {
    const std::vector<std::string> list(argv + 1, argv + argc);
    for (const auto& a : list)
      if (a == "--help" || a == "-h" || a == "--version") inform(a);
    try {
      return read(args::parse_args(list, spec));
    } catch (const args::UsageError& e) {
      fail(e.what());
    } catch (const Error& e) {
      fail(e.what());
    }
  }

 private:
  [[noreturn]] void inform(const std::string& flag) const {
    if (flag == "--version")
      std::cout << name << " " << FLASHMAT_VERSION << "\n";
    else
      std::cout << usage;
    std::exit(0);
  }
};

// "a,b,,c" -> {"a", "b", "c"}.
inline std::vector<std::string> comma_list(const std::string& text) {
  std::vector<std::string> out;
  for (size_t start = 0; start <= text.size();) {
    const size_t end = std::min(text.find(',', start), text.size());
    if (end > start) out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

}  // namespace flashmat::cli
