// Command-line arguments, read the same way by every flashmat program (the flashmat CLI and
// its capture helper, flashmat-server, flashmat-train, -eval and -synth): options may come
// anywhere, "--name=value" and "--name value" both work, a switch takes no value, and a
// number is the whole string inside its allowed range. What each program does with a usage
// error (its message, usage text, exit status 2) stays the program's own.
//
// Contract: parse_args and the number readers throw UsageError, naming the option, for an
// unknown option, a missing value or an out-of-range number; nothing else. Pure functions,
// safe from any thread.
#pragma once

#include <charconv>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace flashmat::args {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// `text` as a T in [lo, hi] (integers or floating point, via from_chars: no sign prefix, no
// spaces, no trailing characters), or UsageError naming `name`.
template <typename T>
T parse_number(const std::string& name, const std::string& text, T lo, T hi) {
  T x{};
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, x);
  if (text.empty() || ec != std::errc() || ptr != end || !(x >= lo && x <= hi)) {
    std::ostringstream msg;
    msg << name << " expects a number in [" << lo << ", " << hi << "], got '" << text << "'";
    throw UsageError(msg.str());
  }
  return x;
}

// "1", "true", "yes" or "" (a bare switch) are true; "0", "false", "no" false; else UsageError.
bool parse_switch(const std::string& name, const std::string& text);

// Which options a command takes.
struct ArgSpec {
  std::set<std::string> values;                // options followed by a value: "--url"
  std::set<std::string> switches;              // options without one: "--wait"
  std::map<std::string, std::string> aliases;  // short spellings: "-o" -> "--output"
  bool positionals = true;                     // whether bare arguments are allowed
};

struct ParsedArgs {
  std::vector<std::string> positional;
  std::map<std::string, std::string> values;  // "--url" -> "http://..."; the last one given wins
  std::map<std::string, bool> switches;       // "--wait" -> true; "--wait=no" -> false

  bool has(const std::string& name) const { return values.count(name) > 0; }
  // Whether the switch was given (and not as "--name=false").
  bool flag(const std::string& name) const {
    auto it = switches.find(name);
    return it != switches.end() && it->second;
  }
  std::string value(const std::string& name, const std::string& fallback = "") const;

  // The option's value as a number in [lo, hi], or `fallback` when it was not given.
  template <typename T>
  T number(const std::string& name, T fallback, T lo, T hi) const {
    auto it = values.find(name);
    return it == values.end() ? fallback : parse_number(name, it->second, lo, hi);
  }
};

// Reads `args` (without the program name) against `spec`. A value option given as
// "--name=" has the empty value; a switch given as "--name=V" is read with parse_switch.
ParsedArgs parse_args(const std::vector<std::string>& args, const ArgSpec& spec);

// The union of several option sets, for commands that share groups of options.
std::set<std::string> join(std::initializer_list<std::set<std::string>> sets);

}  // namespace flashmat::args
