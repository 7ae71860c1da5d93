#include "http/output_cache.h"

namespace flashmat::server {
namespace {

// '/' cannot occur in a capture id, so keys never collide.
std::string key_of(const std::string& id, const std::string& name) { return id + "/" + name; }

}  // namespace

std::shared_ptr<const Output> OutputCache::cached(const std::string& key) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = index_.find(key);
  if (it == index_.end()) return nullptr;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->second;
}

std::shared_ptr<const Output> OutputCache::get(const std::string& id, const std::string& name) {
  const std::string key = key_of(id, name);
  if (auto hit = cached(key)) return hit;
  auto loaded = store_.output(id, name);
  if (!loaded) return nullptr;
  auto out = std::make_shared<const Output>(std::move(*loaded));
  if (out->bytes.size() > max_bytes_ / 4) return out;  // one output must not flush the rest
  std::lock_guard<std::mutex> lock(mutex_);
  if (index_.count(key)) return out;  // another request loaded it meanwhile
  lru_.emplace_front(key, out);
  index_[key] = lru_.begin();
  bytes_ += out->bytes.size();
  while (bytes_ > max_bytes_ && !lru_.empty()) {
    bytes_ -= lru_.back().second->bytes.size();
    index_.erase(lru_.back().first);
    lru_.pop_back();
  }
  return out;
}

std::optional<std::string> OutputCache::etag(const std::string& id, const std::string& name) {
  if (auto hit = cached(key_of(id, name))) return hit->etag;
  return store_.output_etag(id, name);
}

void OutputCache::forget_capture(const std::string& id) {
  const std::string prefix = id + "/";
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = lru_.begin(); it != lru_.end();) {
    if (it->first.compare(0, prefix.size(), prefix) == 0) {
      bytes_ -= it->second->bytes.size();
      index_.erase(it->first);
      it = lru_.erase(it);
    } else {
      ++it;
    }
  }
}

}  // namespace flashmat::server
