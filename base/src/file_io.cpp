// Atomic whole-file writes; see file_io.h.
#include "flashmat/base/file_io.h"

#include <cstdio>
#include <fstream>

#include "flashmat/base/error.h"

namespace flashmat {

void write_file_atomic(const std::string& path, const void* data, size_t size) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();  // a write error may surface only here
    if (!out) {
      std::remove(tmp.c_str());
      throw Error(ErrorCode::kIoError, "cannot write " + tmp);
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(ErrorCode::kIoError, "cannot rename " + tmp + " to " + path);
  }
}

}  // namespace flashmat
