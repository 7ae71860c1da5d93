#include "flashmat/base/args.h"

namespace flashmat::args {

bool parse_switch(const std::string& name, const std::string& text) {
  if (text == "1" || text == "true" || text == "yes" || text.empty()) return true;
  if (text == "0" || text == "false" || text == "no") return false;
  throw UsageError(name + " must be true or false, got '" + text + "'");
}

std::string ParsedArgs::value(const std::string& name, const std::string& fallback) const {
  auto it = values.find(name);
  return it == values.end() ? fallback : it->second;
}

ParsedArgs parse_args(const std::vector<std::string>& args, const ArgSpec& spec) {
  ParsedArgs p;
  for (size_t i = 0; i < args.size(); ++i) {
    std::string a = args[i];
    if (auto alias = spec.aliases.find(a); alias != spec.aliases.end()) a = alias->second;
    if (a.size() < 2 || a[0] != '-') {
      if (!spec.positionals) throw UsageError("unexpected argument '" + a + "'");
      p.positional.push_back(a);
      continue;
    }
    std::string name = a, value;
    bool inline_value = false;
    if (auto eq = a.find('='); eq != std::string::npos && a.rfind("--", 0) == 0) {
      name = a.substr(0, eq);
      value = a.substr(eq + 1);
      inline_value = true;
    }
    if (spec.switches.count(name)) {
      p.switches[name] = parse_switch(name, value);
    } else if (spec.values.count(name)) {
      if (!inline_value) {
        if (i + 1 >= args.size()) throw UsageError(name + " needs a value");
        value = args[++i];
      }
      p.values[name] = value;
    } else {
      throw UsageError("unknown option '" + a + "'");
    }
  }
  return p;
}

std::set<std::string> join(std::initializer_list<std::set<std::string>> sets) {
  std::set<std::string> out;
  for (const auto& s : sets) out.insert(s.begin(), s.end());
  return out;
}

}  // namespace flashmat::args
