// PNG, map-set and dataset I/O (see map_io.h for the storage conventions).
#include "flashmat/maps/map_io.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <system_error>

#include "flashmat/base/error.h"
#include "flashmat/base/file_io.h"
#include "flashmat/photo/png_encode.h"

namespace flashmat {

namespace fs = std::filesystem;

namespace {

constexpr uint8_t kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

void check_bit_depth(int bit_depth) {
  if (bit_depth != 8 && bit_depth != 16) {
    throw Error(ErrorCode::kInvalidArgument,
                "PNG bit depth must be 8 or 16, got " + std::to_string(bit_depth));
  }
}

// Messages leave the path out: callers wrap with with_path().
std::vector<uint8_t> read_file(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw Error(ErrorCode::kIoError, "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw Error(ErrorCode::kIoError,
                std::string("cannot open for reading: ") + std::strerror(errno));
  }
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(ErrorCode::kIoError, "read failed");
  return bytes;
}

void write_file(const fs::path& path, const std::vector<uint8_t>& bytes) {
  write_file_atomic(path.string(), bytes);
}

// Runs `f`, prefixing any flashmat::Error message with the file it concerns.
template <typename F>
auto with_path(const fs::path& path, F&& f) {
  try {
    return f();
  } catch (const Error& e) {
    throw Error(e.code(), path.string() + ": " + e.what());
  }
}

// Declared size from IHDR, checked before OpenCV allocates anything for it.
void check_png_header(const std::vector<uint8_t>& bytes, int64_t max_pixels) {
  if (bytes.empty()) throw Error(ErrorCode::kEmptyInput, "PNG data is empty (0 bytes)");
  if (bytes.size() < sizeof(kPngMagic) ||
      std::memcmp(bytes.data(), kPngMagic, sizeof(kPngMagic)) != 0) {
    throw Error(ErrorCode::kNotAnImage, "not a PNG image (unrecognised signature)");
  }
  if (bytes.size() < 24 || std::memcmp(bytes.data() + 12, "IHDR", 4) != 0) {
    throw Error(ErrorCode::kCorruptImage, "PNG image is corrupt: missing IHDR");
  }
  auto be32 = [&](size_t at) {
    return (int64_t(bytes[at]) << 24) | (int64_t(bytes[at + 1]) << 16) |
           (int64_t(bytes[at + 2]) << 8) | int64_t(bytes[at + 3]);
  };
  const int64_t width = be32(16), height = be32(20);
  if (width == 0 || height == 0) {
    throw Error(ErrorCode::kCorruptImage, "PNG image is corrupt: zero size");
  }
  // The format caps each side at 2^31 - 1, which also keeps the product below 2^62.
  if (width > 0x7fffffff || height > 0x7fffffff) {
    throw Error(ErrorCode::kCorruptImage, "PNG image is corrupt: a side over 2^31 - 1");
  }
  if (width * height > max_pixels) {
    throw Error(ErrorCode::kImageTooLarge,
                "PNG declares " + std::to_string(width) + "x" + std::to_string(height) +
                    " pixels, over the limit of " + std::to_string(max_pixels));
  }
}

void check_image_shape(const at::Tensor& image) {
  if (!image.defined() || image.dim() != 3 || (image.size(0) != 1 && image.size(0) != 3) ||
      image.size(1) < 1 || image.size(2) < 1) {
    throw Error(ErrorCode::kInvalidArgument, "image to encode must be [C,H,W] with C = 1 or 3");
  }
}

// Maps in [B,C,H,W] -> the single image of a batch-1 set, [C,H,W].
at::Tensor only_element(const at::Tensor& map) {
  if (map.size(0) != 1) {
    throw Error(ErrorCode::kInvalidArgument,
                "maps are written one material at a time (batch 1), got batch " +
                    std::to_string(map.size(0)));
  }
  return map[0];
}

at::Tensor normal_to_unit(const at::Tensor& normal, NormalConvention convention) {
  at::Tensor encoded = (normal.to(at::kFloat) + 1.0) * 0.5;
  if (convention == NormalConvention::kDirectX) {
    encoded = at::cat(
        {encoded.narrow(-3, 0, 1), 1.0 - encoded.narrow(-3, 1, 1), encoded.narrow(-3, 2, 1)}, -3);
  }
  return encoded;
}

at::Tensor unit_to_normal(const at::Tensor& encoded, NormalConvention convention) {
  at::Tensor n = encoded * 2.0 - 1.0;
  if (convention == NormalConvention::kDirectX) {
    n = at::cat({n.narrow(-3, 0, 1), -n.narrow(-3, 1, 1), n.narrow(-3, 2, 1)}, -3);
  }
  const at::Tensor length = vector_length(n);
  const at::Tensor up = at::zeros_like(n);
  up.narrow(-3, 2, 1).fill_(1.0);
  // Mid-grey (128,128,128) is the shortest 8-bit vector, length ~0.007: no direction at all.
  return at::where(length > 0.01, n / length.clamp_min(0.01), up);
}

}  // namespace

// ---- Single images ----------------------------------------------------------------------

at::Tensor srgb_to_linear(const at::Tensor& encoded) {
  const at::Tensor c = encoded.clamp(0.0, 1.0);
  // Each branch sees only inputs it is valid for, so where() never mixes in an inf gradient.
  return at::where(c <= 0.04045, c / 12.92, ((c.clamp_min(0.04045) + 0.055) / 1.055).pow(2.4));
}

at::Tensor linear_to_srgb(const at::Tensor& linear) {
  const at::Tensor c = linear.clamp(0.0, 1.0);
  return at::where(c <= 0.0031308, c * 12.92,
                   1.055 * c.clamp_min(0.0031308).pow(1.0 / 2.4) - 0.055);
}

at::Tensor luminance(const at::Tensor& rgb) {
  return rgb.narrow(1, 0, 1) * 0.2126 + rgb.narrow(1, 1, 1) * 0.7152 + rgb.narrow(1, 2, 1) * 0.0722;
}

namespace {

// [C,H,W] in [0,1] -> an 8- or 16-bit OpenCV image (BGR for colour), optionally sRGB-encoded.
cv::Mat quantise(const at::Tensor& image, bool srgb, int bit_depth) {
  const at::Tensor t = image.detach().to(at::kCPU, at::kFloat).contiguous();
  return quantise_image(FloatImage::planar(t.data_ptr<float>(), static_cast<int>(t.size(0)),
                                           static_cast<int>(t.size(1)), static_cast<int>(t.size(2))),
                        srgb, bit_depth);
}

std::vector<uint8_t> encode_as(const cv::Mat& image, const char* ext, const std::vector<int>& params,
                               const char* what) {
  std::vector<uint8_t> bytes;
  try {
    if (!cv::imencode(ext, image, bytes, params)) {
      throw Error(ErrorCode::kIoError, std::string(what) + " encoding failed");
    }
  } catch (const cv::Exception& e) {
    throw Error(ErrorCode::kIoError, std::string(what) + " encoding failed: " + e.what());
  }
  return bytes;
}

}  // namespace

std::vector<uint8_t> encode_png(const at::Tensor& image, const PngOptions& options) {
  check_image_shape(image);
  check_bit_depth(options.bit_depth);
  return encode_as(quantise(image, options.srgb, options.bit_depth), ".png", {}, "PNG");
}

std::vector<uint8_t> encode_jpeg(const at::Tensor& image, int quality) {
  check_image_shape(image);
  if (quality < 1 || quality > 100) {
    throw Error(ErrorCode::kInvalidArgument,
                "JPEG quality must be in [1, 100], got " + std::to_string(quality));
  }
  return encode_as(quantise(image, true, 8), ".jpg", {cv::IMWRITE_JPEG_QUALITY, quality}, "JPEG");
}

std::vector<uint8_t> read_file_bytes(const fs::path& path) {
  return with_path(path, [&] { return read_file(path); });
}

void write_png(const fs::path& path, const at::Tensor& image, const PngOptions& options) {
  write_file(path, encode_png(image, options));
}

void write_jpeg(const fs::path& path, const at::Tensor& image, int quality) {
  write_file(path, encode_jpeg(image, quality));
}

at::Tensor decode_png(const std::vector<uint8_t>& bytes, const PngOptions& options, int channels) {
  if (channels != 0 && channels != 1 && channels != 3) {
    throw Error(ErrorCode::kInvalidArgument, "channels must be 0, 1 or 3");
  }
  check_png_header(bytes, options.max_pixels);
  cv::Mat image;
  try {
    image = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error(ErrorCode::kCorruptImage, std::string("PNG image failed to decode: ") + e.what());
  }
  if (image.empty() || (image.depth() != CV_8U && image.depth() != CV_16U)) {
    throw Error(ErrorCode::kCorruptImage, "PNG image failed to decode");
  }
  // Grey+alpha arrives as BGRA from OpenCV; either way keep colour, drop alpha.
  if (image.channels() == 4) {
    cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  } else if (image.channels() == 2) {
    cv::extractChannel(image, image, 0);
  }
  cv::Mat real;
  image.convertTo(real, CV_32F, image.depth() == CV_8U ? 1.0 / 255.0 : 1.0 / 65535.0);
  const int stored = real.channels();
  at::Tensor t = at::from_blob(real.data, {real.rows, real.cols, stored}, at::kFloat)
                     .permute({2, 0, 1})
                     .clone();
  if (stored == 3) t = t.flip({0});  // BGR -> RGB
  if (options.srgb) t = srgb_to_linear(t);
  if (channels == 1 && stored == 3) t = t.mean(0, true);
  if (channels == 3 && stored == 1) t = t.expand({3, -1, -1}).contiguous();
  return t.contiguous();
}

at::Tensor read_png(const fs::path& path, const PngOptions& options, int channels) {
  return with_path(path, [&] { return decode_png(read_file(path), options, channels); });
}

// ---- Exported map sets ------------------------------------------------------------------

const char* map_file_name(MapKind kind) {
  switch (kind) {
    case MapKind::kNormal: return "normal.png";
    case MapKind::kDiffuse: return "diffuse.png";
    case MapKind::kRoughness: return "roughness.png";
    case MapKind::kSpecular: return "specular.png";
  }
  return "unknown.png";
}

std::vector<uint8_t> encode_map_png(const Svbrdf& maps, MapKind kind, const MapIoOptions& options) {
  maps.check();
  PngOptions png;
  png.bit_depth = options.bit_depth;
  switch (kind) {
    case MapKind::kNormal:
      return encode_png(normal_to_unit(only_element(maps.normal), options.normal_convention), png);
    case MapKind::kRoughness: return encode_png(only_element(maps.roughness), png);
    case MapKind::kDiffuse:
    case MapKind::kSpecular:
      png.srgb = options.srgb_albedo;
      return encode_png(only_element(kind == MapKind::kDiffuse ? maps.diffuse : maps.specular),
                        png);
  }
  throw Error(ErrorCode::kInvalidArgument, "unknown map kind");
}

at::Tensor decode_map_png(const std::vector<uint8_t>& bytes, MapKind kind,
                          const MapIoOptions& options) {
  PngOptions png;
  switch (kind) {
    case MapKind::kNormal:
      return unit_to_normal(decode_png(bytes, png, 3), options.normal_convention).unsqueeze(0);
    case MapKind::kRoughness: return decode_png(bytes, png, 1).unsqueeze(0);
    case MapKind::kDiffuse:
    case MapKind::kSpecular:
      png.srgb = options.srgb_albedo;
      return decode_png(bytes, png, 3).unsqueeze(0);
  }
  throw Error(ErrorCode::kInvalidArgument, "unknown map kind");
}

void write_maps(const fs::path& dir, const Svbrdf& maps, const MapIoOptions& options) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(ErrorCode::kIoError, "cannot create " + dir.string() + ": " + ec.message());
  for (MapKind kind :
       {MapKind::kNormal, MapKind::kDiffuse, MapKind::kRoughness, MapKind::kSpecular}) {
    write_file(dir / map_file_name(kind), encode_map_png(maps, kind, options));
  }
}

Svbrdf read_maps(const fs::path& dir, const MapIoOptions& options) {
  auto read = [&](MapKind kind) {
    const fs::path path = dir / map_file_name(kind);
    return with_path(path, [&] { return decode_map_png(read_file(path), kind, options); });
  };
  Svbrdf maps{read(MapKind::kNormal), read(MapKind::kDiffuse), read(MapKind::kRoughness),
              read(MapKind::kSpecular)};
  for (const at::Tensor* t : {&maps.normal, &maps.roughness, &maps.specular}) {
    if (t->size(2) != maps.diffuse.size(2) || t->size(3) != maps.diffuse.size(3)) {
      throw Error(ErrorCode::kCorruptImage,
                  "the map files in " + dir.string() + " have different sizes");
    }
  }
  return maps;
}

// ---- The paper's dataset format -----------------------------------------------------------

DatasetSample decode_dataset_sample(const std::vector<uint8_t>& bytes,
                                    const DatasetOptions& options) {
  PngOptions png;
  png.max_pixels = options.max_pixels;
  const at::Tensor image = decode_png(bytes, png, 3);  // [3, S, 5S]
  const int64_t side = image.size(1);
  if (image.size(2) != 5 * side) {
    throw Error(ErrorCode::kCorruptImage,
                "a dataset sample is 5 square tiles side by side (width = 5 x height), got " +
                    std::to_string(image.size(2)) + "x" + std::to_string(side));
  }
  auto tile = [&](int i) { return image.narrow(2, i * side, side).unsqueeze(0); };
  DatasetSample sample;
  sample.input = srgb_to_linear(tile(0)).contiguous();
  sample.maps.normal = unit_to_normal(tile(1), options.normal_convention).contiguous();
  sample.maps.diffuse = tile(2).contiguous();
  sample.maps.roughness = tile(3).mean(1, true);
  sample.maps.specular = tile(4).contiguous();
  return sample;
}

DatasetSample read_dataset_sample(const fs::path& path, const DatasetOptions& options) {
  return with_path(path, [&] { return decode_dataset_sample(read_file(path), options); });
}

std::vector<uint8_t> encode_dataset_sample(const DatasetSample& sample,
                                           const DatasetOptions& options) {
  const Svbrdf& maps = sample.maps;
  maps.check();
  const int64_t side = maps.height();
  if (maps.width() != side || !sample.input.defined() || sample.input.dim() != 4 ||
      sample.input.size(0) != 1 || sample.input.size(1) != 3 || sample.input.size(2) != side ||
      sample.input.size(3) != side) {
    throw Error(ErrorCode::kInvalidArgument,
                "a dataset sample needs square maps and a [1,3,S,S] input of the same size");
  }
  const at::TensorOptions cpu = at::TensorOptions().dtype(at::kFloat).device(at::kCPU);
  const at::Tensor strip = at::cat(
      {linear_to_srgb(sample.input[0].to(cpu)),
       normal_to_unit(only_element(maps.normal).to(cpu), options.normal_convention),
       only_element(maps.diffuse).to(cpu), only_element(maps.roughness).to(cpu).expand({3, -1, -1}),
       only_element(maps.specular).to(cpu)},
      2);
  PngOptions png;
  png.bit_depth = options.bit_depth;
  return encode_png(strip, png);
}

void write_dataset_sample(const fs::path& path, const DatasetSample& sample,
                          const DatasetOptions& options) {
  write_file(path, encode_dataset_sample(sample, options));
}

DatasetFolder::DatasetFolder(const fs::path& dir, const DatasetOptions& options)
    : options_(options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw Error(ErrorCode::kIoError, dir.string() + " is not a readable directory");
  }
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::string ext = it->path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    std::error_code file_ec;
    if (ext == ".png" && it->is_regular_file(file_ec)) files_.push_back(it->path());
  }
  if (ec) throw Error(ErrorCode::kIoError, "cannot list " + dir.string() + ": " + ec.message());
  std::sort(files_.begin(), files_.end());
}

const fs::path& DatasetFolder::path(size_t index) const {
  if (index >= files_.size()) {
    throw Error(ErrorCode::kInvalidArgument, "dataset index " + std::to_string(index) +
                                                 " out of range (size " +
                                                 std::to_string(files_.size()) + ")");
  }
  return files_[index];
}

DatasetSample DatasetFolder::load(size_t index) const {
  return read_dataset_sample(path(index), options_);
}

}  // namespace flashmat
