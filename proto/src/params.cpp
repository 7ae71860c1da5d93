// Capture parameters: the one place that decides what a valid capture request is.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/base/error.h"
#include "flashmat/base/refine_budget.h"
#include "flashmat/base/symmetries.h"
#include "flashmat/proto/api.h"

namespace flashmat::proto {
namespace {

[[noreturn]] void bad(const std::string& name, const std::string& why) {
  throw Error(ErrorCode::kInvalidArgument, "parameter '" + printable(name) + "' " + why);
}

// Plain decimal notation only: strtod alone also takes hex ("0x100" is 256), "inf" and "nan".
bool is_decimal(const std::string& text, bool integer) {
  size_t i = 0;
  auto digits = [&] {
    const size_t start = i;
    while (i < text.size() && text[i] >= '0' && text[i] <= '9') ++i;
    return i > start;
  };
  if (!integer && i < text.size() && (text[i] == '-' || text[i] == '+')) ++i;
  bool whole = digits();
  if (integer) return whole && i == text.size();
  bool fraction = false;
  if (i < text.size() && text[i] == '.') {
    ++i;
    fraction = digits();
  }
  if (!whole && !fraction) return false;
  if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    if (i < text.size() && (text[i] == '-' || text[i] == '+')) ++i;
    if (!digits()) return false;
  }
  return i == text.size();
}

double parse_number(const std::string& name, const std::string& text, double lo, double hi,
                    bool integer = false) {
  if (text.empty() || text.size() > 32) bad(name, "must be a number");
  if (!is_decimal(text, integer))
    bad(name,
        std::string(integer ? "must be a whole number in decimal digits" : "must be a number") +
            ", got '" + printable(text) + "'");
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(text.c_str(), &end);
  if (errno != 0 || end != text.c_str() + text.size() || !std::isfinite(v))
    bad(name, "must be a number, got '" + printable(text) + "'");
  if (v < lo || v > hi) {
    char range[64];
    std::snprintf(range, sizeof range, "between %g and %g", lo, hi);
    bad(name, std::string("must be ") + range + ", got '" + printable(text) + "'");
  }
  return v;
}

// Length in bytes of the printable character at text[i]: well-formed UTF-8 (no overlongs,
// surrogates or code points past U+10FFFF) that is not a C0/C1 control or DEL; 0 otherwise.
// A name is shown in pages and written in JSON as given.
size_t printable_char_at(const std::string& text, size_t i) {
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  const size_t n = text.size();
  const unsigned c = s[i];
  if (c < 0x80) return (c < 0x20 || c == 0x7f) ? 0 : 1;
  const size_t len = c >= 0xf0 ? 4 : c >= 0xe0 ? 3 : c >= 0xc2 ? 2 : 0;
  if (len == 0 || c > 0xf4 || i + len > n) return 0;
  unsigned cp = c & (0xff >> (len + 1));
  for (size_t k = 1; k < len; ++k) {
    if ((s[i + k] & 0xc0) != 0x80) return 0;
    cp = (cp << 6) | (s[i + k] & 0x3f);
  }
  if ((len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10ffff)) ||
      (cp >= 0xd800 && cp <= 0xdfff) || (cp >= 0x80 && cp < 0xa0))
    return 0;
  return len;
}

bool is_printable_utf8(const std::string& text) {
  for (size_t i = 0; i < text.size();) {
    const size_t len = printable_char_at(text, i);
    if (len == 0) return false;
    i += len;
  }
  return true;
}

}  // namespace

bool CaptureParams::operator==(const CaptureParams& o) const {
  return fov_degrees == o.fov_degrees && focal_length_35mm == o.focal_length_35mm &&
         linear == o.linear && resolution == o.resolution && symmetries == o.symmetries &&
         name == o.name && tileable == o.tileable && refine == o.refine;
}

bool RefinementReport::operator==(const RefinementReport& o) const {
  return budget == o.budget && renders == o.renders && questioned == o.questioned &&
         dielectric == o.dielectric && finish_roughness == o.finish_roughness &&
         network_score == o.network_score && dielectric_score == o.dielectric_score &&
         exposure == o.exposure && photo_error_before == o.photo_error_before &&
         photo_error_after == o.photo_error_after && clipped_share == o.clipped_share &&
         network_specular == o.network_specular && network_hole == o.network_hole &&
         milliseconds == o.milliseconds;
}

std::optional<std::string> capture_name_from(const std::string& text) {
  std::string out;
  for (size_t i = 0; i < text.size();) {
    const size_t len = printable_char_at(text, i);
    const size_t take = len ? len : 1;
    if (out.size() + take > kMaxCaptureNameBytes) break;
    if (len)
      out.append(text, i, len);
    else
      out += '?';
    i += take;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  size_t start = out.find_first_not_of(' ');
  if (start == std::string::npos) return std::nullopt;
  return out.substr(start);
}

const std::vector<std::string>& capture_param_names() {
  static const std::vector<std::string> names = {"fov_degrees", "focal_length_35mm", "linear",
                                                 "resolution", "symmetries", "name",
                                                 "tileable", "refine"};
  return names;
}

CaptureParams parse_capture_params(const std::vector<std::pair<std::string, std::string>>& fields,
                                   int max_resolution) {
  CaptureParams p;
  std::set<std::string> seen;
  for (const auto& [name, value] : fields) {
    if (!seen.insert(name).second) bad(name, "is given more than once");
    if (name == "fov_degrees") {
      p.fov_degrees = parse_number(name, value, kMinFovDegrees, kMaxFovDegrees);
    } else if (name == "focal_length_35mm") {
      p.focal_length_35mm = parse_number(name, value, 1.0, 2000.0);
    } else if (name == "linear" || name == "tileable") {
      bool& flag = name == "linear" ? p.linear : p.tileable;
      if (value == "true" || value == "1")
        flag = true;
      else if (value == "false" || value == "0")
        flag = false;
      else
        bad(name, "must be true or false, got '" + printable(value) + "'");
    } else if (name == "resolution") {
      double r = parse_number(name, value, kResolutionStep, 1 << 14, true);
      if (r != std::floor(r) || static_cast<int>(r) % kResolutionStep != 0 ||
          static_cast<int>(r) > max_resolution)
        bad(name, "must be a multiple of " + std::to_string(kResolutionStep) + " up to " +
                      std::to_string(max_resolution) + ", got '" + printable(value) + "'");
      p.resolution = static_cast<int>(r);
    } else if (name == "symmetries") {
      const double n = parse_number(name, value, 1, 8, true);
      if (n != std::floor(n) || !valid_symmetries(static_cast<int>(n)))
        bad(name, "must be 1, 2, 4 or 8, got '" + printable(value) + "'");
      p.symmetries = static_cast<int>(n);
    } else if (name == "refine") {
      const double n = parse_number(name, value, 0, kMaxRefineRenders, true);
      if (n != 0 && n < kMinRefineRenders)
        bad(name, "must be 0 (off) or " + std::to_string(kMinRefineRenders) + " to " +
                      std::to_string(kMaxRefineRenders) + " renders, got '" + printable(value) +
                      "'");
      p.refine = static_cast<int>(n);
    } else if (name == "name") {
      if (value.empty() || value.size() > kMaxCaptureNameBytes)
        bad(name, "must be 1 to " + std::to_string(kMaxCaptureNameBytes) + " bytes long");
      if (!is_printable_utf8(value))
        bad(name, "must be UTF-8 text without control characters");
      p.name = value;
    } else {
      std::string known;
      for (const auto& n : capture_param_names()) known += (known.empty() ? "" : ", ") + n;
      bad(name, "is not known (known: " + known + ")");
    }
  }
  if (p.fov_degrees && p.focal_length_35mm)
    bad("fov_degrees", "cannot be combined with focal_length_35mm (give one)");
  return p;
}

std::vector<std::pair<std::string, std::string>> capture_param_fields(const CaptureParams& p) {
  std::vector<std::pair<std::string, std::string>> out;
  auto num = [](double v) {
    nlohmann::json j = v;  // shortest round-trip text
    return j.dump();
  };
  if (p.fov_degrees) out.emplace_back("fov_degrees", num(*p.fov_degrees));
  if (p.focal_length_35mm) out.emplace_back("focal_length_35mm", num(*p.focal_length_35mm));
  if (p.linear) out.emplace_back("linear", "true");
  if (p.resolution != 256) out.emplace_back("resolution", std::to_string(p.resolution));
  if (p.symmetries) out.emplace_back("symmetries", std::to_string(*p.symmetries));
  if (p.name) out.emplace_back("name", *p.name);
  if (p.tileable) out.emplace_back("tileable", "true");
  if (p.refine) out.emplace_back("refine", std::to_string(p.refine));
  return out;
}

std::string canonical_params(const CaptureParams& p) {
  nlohmann::json j = {{"fov_degrees", nullptr},
                      {"focal_length_35mm", nullptr},
                      {"linear", p.linear},
                      {"resolution", p.resolution}};
  if (p.fov_degrees) j["fov_degrees"] = *p.fov_degrees;
  if (p.focal_length_35mm) j["focal_length_35mm"] = *p.focal_length_35mm;
  // Only when asked for, so captures stored before the parameter existed keep their digests.
  if (p.symmetries) j["symmetries"] = *p.symmetries;
  // Only when asked for, as symmetries. No name: a label, not an input of the capture.
  if (p.tileable) j["tileable"] = true;
  if (p.refine) j["refine"] = p.refine;  // only when asked for, as symmetries
  return j.dump();  // nlohmann's object keys are sorted
}

}  // namespace flashmat::proto
