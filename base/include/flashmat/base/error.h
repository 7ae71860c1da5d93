// Typed errors for everything a user or client controls (photo bytes, parameters, files,
// weights). Callers switch on `code()`: the server maps it to an HTTP status and a problem
// type, the CLI prints `what()` and exits non-zero. Header-only and torch-free.
#pragma once

#include <stdexcept>
#include <string>

namespace flashmat {

enum class ErrorCode {
  kEmptyInput,        // zero bytes where an image or file was expected
  kNotAnImage,        // bytes that no supported decoder recognises
  kCorruptImage,      // a recognised format that fails to decode (truncated JPEG, bad PNG)
  kImageTooLarge,     // declared dimensions over the configured pixel limit
  kImageTooSmall,     // too few pixels left after cropping to the training field of view
  kInvalidArgument,   // a parameter out of range or inconsistent with others
  kIoError,           // a file that cannot be read or written
  kBadWeights,        // a weights file that is truncated, malformed or does not match the model
  kUnsupported,       // a valid request this build cannot serve (e.g. CUDA without CUDA)
};

// Stable identifier for an error code, e.g. "image-too-large"; used in problem types and logs.
inline const char* error_code_name(ErrorCode code) {
  switch (code) {
    case ErrorCode::kEmptyInput: return "empty-input";
    case ErrorCode::kNotAnImage: return "not-an-image";
    case ErrorCode::kCorruptImage: return "corrupt-image";
    case ErrorCode::kImageTooLarge: return "image-too-large";
    case ErrorCode::kImageTooSmall: return "image-too-small";
    case ErrorCode::kInvalidArgument: return "invalid-argument";
    case ErrorCode::kIoError: return "io-error";
    case ErrorCode::kBadWeights: return "bad-weights";
    case ErrorCode::kUnsupported: return "unsupported";
  }
  return "unknown";
}

class Error : public std::runtime_error {
 public:
  Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const { return code_; }

 private:
  ErrorCode code_;
};

}  // namespace flashmat
