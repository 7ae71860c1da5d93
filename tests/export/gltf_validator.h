// Runs the Khronos glTF validator (tools/gltf/validate.js, installed by deploy/install-deps.sh)
// on a file, for the export and service tests.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace flashmat::test {

struct ValidatorReport {
  int exit_code = -1;  // 0: no error
  std::string text;    // "<file>: N errors, N warnings, N infos" and the messages
};

inline ValidatorReport validate_gltf(const std::string& path) {
  ValidatorReport r;
  const std::string command = "node '" + std::string(FLASHMAT_SOURCE_DIR) +
                              "/tools/gltf/validate.js' '" + path + "' 2>&1";
  FILE* p = popen(command.c_str(), "r");
  if (!p) return r;
  char line[512];
  while (fgets(line, sizeof line, p)) r.text += line;
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace flashmat::test
