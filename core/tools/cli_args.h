// Command-line handling shared by the flashmat-* tools: one place decides how a bad argument is
// reported (the message, the tool's usage text, exit status 2), how --help and --version are
// answered (on stdout, exit status 0) and how numbers are parsed (the whole string must be a
// number inside the allowed range). Includers are built with FLASHMAT_VERSION defined
// (flashmat_stamp_version in cmake/FlashmatTargets.cmake).
#pragma once

#include <charconv>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <system_error>

namespace flashmat::cli {

struct Tool {
  const char* name;   // "flashmat-train"
  const char* usage;  // the full usage text

  [[noreturn]] void fail(const std::string& message) const {
    std::cerr << name << ": " << message << "\n\n" << usage;
    std::exit(2);
  }

  // --help and -h print the usage, --version the tool's name and version.
  static bool is_informational(const std::string& flag) {
    return flag == "--help" || flag == "-h" || flag == "--version";
  }
  [[noreturn]] void inform(const std::string& flag) const {
    if (flag == "--version")
      std::cout << name << " " << FLASHMAT_VERSION << "\n";
    else
      std::cout << usage;
    std::exit(0);
  }

  // `text` as a T in [lo, hi], or a usage error naming `flag`.
  template <typename T>
  T number(const std::string& flag, const std::string& text, T lo, T hi) const {
    T x{};
    const char* end = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(text.data(), end, x);
    if (text.empty() || ec != std::errc() || ptr != end || !(x >= lo && x <= hi)) {
      std::ostringstream msg;
      msg << flag << " expects a number in [" << lo << ", " << hi << "], got '" << text << "'";
      fail(msg.str());
    }
    return x;
  }
};

}  // namespace flashmat::cli
