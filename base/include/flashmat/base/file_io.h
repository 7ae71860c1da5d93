// Whole-file writes that readers never see half done, for everything flashmat writes that
// another process or a later run reads: weights, training logs, downloaded captures, the
// server's port file.
//
// Contract: write_file_atomic writes to `path` + ".tmp" and renames it over `path`, so a reader
// sees the old file or the whole new one. It throws Error(kIoError) naming the file when
// either step fails, and then leaves no temporary behind. Thread-safe for different paths.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace flashmat {

void write_file_atomic(const std::string& path, const void* data, size_t size);
inline void write_file_atomic(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}
inline void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes) {
  write_file_atomic(path, bytes.data(), bytes.size());
}

}  // namespace flashmat
