// Reads the two EXIF tags the pipeline uses (orientation, 35 mm-equivalent focal length) with
// libexif. EXIF comes from the uploader, so anything malformed is ignored rather than fatal.
#include <libexif/exif-data.h>

#include <memory>

#include "photo_internal.h"

namespace flashmat::photo_detail {

namespace {

struct ExifDataDeleter {
  void operator()(ExifData* data) const { exif_data_unref(data); }
};

// First component of a SHORT or LONG entry, if there is one.
std::optional<uint32_t> integer_tag(ExifData* data, ExifIfd ifd, ExifTag tag) {
  ExifEntry* entry = exif_content_get_entry(data->ifd[ifd], tag);
  if (!entry || !entry->data || entry->components < 1) return std::nullopt;
  const ExifByteOrder order = exif_data_get_byte_order(data);
  if (entry->format == EXIF_FORMAT_SHORT && entry->size >= 2) {
    return exif_get_short(entry->data, order);
  }
  if (entry->format == EXIF_FORMAT_LONG && entry->size >= 4) {
    return exif_get_long(entry->data, order);
  }
  return std::nullopt;
}

}  // namespace

ExifInfo read_exif(const std::vector<uint8_t>& exif_block) {
  ExifInfo info;
  if (exif_block.empty()) return info;
  std::unique_ptr<ExifData, ExifDataDeleter> data(exif_data_new());
  if (!data) return info;
  // Read what is there: "following the specification" would add default tags and hide absence.
  exif_data_unset_option(data.get(), EXIF_DATA_OPTION_FOLLOW_SPECIFICATION);
  exif_data_load_data(data.get(), exif_block.data(), static_cast<unsigned>(exif_block.size()));

  if (auto o = integer_tag(data.get(), EXIF_IFD_0, EXIF_TAG_ORIENTATION); o && *o >= 1 && *o <= 8) {
    info.orientation = static_cast<int>(*o);
  }
  // 0 means "unknown" in the standard.
  if (auto f = integer_tag(data.get(), EXIF_IFD_EXIF, EXIF_TAG_FOCAL_LENGTH_IN_35MM_FILM);
      f && *f > 0) {
    info.focal_length_35mm = static_cast<double>(*f);
  }
  return info;
}

}  // namespace flashmat::photo_detail
