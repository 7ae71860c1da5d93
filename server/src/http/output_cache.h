// Private to the service: recently served outputs (maps, previews, the stored SVBRDF) in
// memory, so that a hot capture's GETs do not read its bytes from the database each time
// (over the network, on PostgreSQL).
//
// Safe because outputs are immutable: a store writes a capture's outputs once, in the same
// transaction that marks it done, and never changes them; a new capture has a new id. What
// the cache cannot know is a delete made through another server, so callers look the capture
// up in the store first (find_capture: 404 once deleted) and only then ask here. Bounded by
// bytes, least recently used out first.
// Thread safety: all methods are safe for concurrent use (one mutex; loads run outside it).
#pragma once

#include <cstddef>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include "store/store.h"

namespace flashmat::server {

class OutputCache {
 public:
  OutputCache(Store& store, size_t max_bytes) : store_(store), max_bytes_(max_bytes) {}

  // The output, from memory or else the store (then kept); null when the store has none.
  std::shared_ptr<const Output> get(const std::string& id, const std::string& name);
  // Its ETag, without reading the bytes when they are not cached.
  std::optional<std::string> etag(const std::string& id, const std::string& name);
  void forget_capture(const std::string& id);  // after a delete through this server

 private:
  using Entry = std::pair<std::string, std::shared_ptr<const Output>>;  // key, output
  std::shared_ptr<const Output> cached(const std::string& key);

  Store& store_;
  const size_t max_bytes_;
  std::mutex mutex_;  // guards everything below
  std::list<Entry> lru_;  // most recent first
  std::unordered_map<std::string, std::list<Entry>::iterator> index_;
  size_t bytes_ = 0;
};

}  // namespace flashmat::server
