// glibc malloc tuning; see memory.h.
#include "flashmat/base/memory.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <sys/auxv.h>
#include <unistd.h>

#include <cstring>

extern char** environ;

namespace flashmat {

bool keep_freed_memory(FreedMemory policy) {
#if defined(__GLIBC__)
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
  if (policy == FreedMemory::kKeep) return mallopt(M_MMAP_MAX, 0) == 1 && trim_ok;
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
  const bool arena_ok = mallopt(M_ARENA_MAX, 1) == 1;
  return mmap_ok && trim_ok && arena_ok;
#else
  (void)policy;
  return true;
#endif
}

namespace {
constexpr const char* kTunables = "GLIBC_TUNABLES=";
constexpr const char* kHugePagesKey = "glibc.malloc.hugetlb=";
constexpr const char* kHugePages = "glibc.malloc.hugetlb=1";
}  // namespace

bool sets_huge_pages(char** environment) {
  for (char** e = environment; e && *e; ++e)
    if (std::strncmp(*e, kTunables, std::strlen(kTunables)) == 0 &&
        std::strstr(*e, kHugePagesKey) != nullptr)
      return true;
  return false;
}

std::vector<std::string> huge_page_environment(char** environment) {
  std::vector<std::string> out;
  bool found = false;
  for (char** e = environment; e && *e; ++e) {
    std::string entry = *e;
    if (entry.rfind(kTunables, 0) == 0) {
      found = true;
      if (entry.find(kHugePagesKey) == std::string::npos)
        entry += (entry.size() > std::strlen(kTunables) ? ":" : "") + std::string(kHugePages);
    }
    out.push_back(entry);
  }
  if (!found) out.push_back(kTunables + std::string(kHugePages));
  return out;
}

void reexec_with_huge_pages(char** argv) {
  if (sets_huge_pages(environ)) return;
#if defined(__GLIBC__)
  // A setuid or capability-carrying program gets GLIBC_TUNABLES filtered out by the loader:
  // it would re-execute forever.
  if (getauxval(AT_SECURE) != 0) return;
#endif
  // Once only, whatever the loader does with the environment.
  constexpr const char* kMarker = "FLASHMAT_REEXECUTED=1";
  for (char** e = environ; e && *e; ++e)
    if (std::strcmp(*e, kMarker) == 0) return;
  std::vector<std::string> env = huge_page_environment(environ);
  env.push_back(kMarker);
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  execve("/proc/self/exe", argv, envp.data());  // returns only on failure
}

}  // namespace flashmat
