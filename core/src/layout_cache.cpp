#include "layout_cache.hpp"

#include <cstddef>
#include <list>
#include <mutex>
#include <utility>

#include "fcmi/oracle.hpp"

namespace fcmi::detail {

namespace {

struct LayoutKey {
  std::vector<int> group;
  int beams = 0;
  int width = 0;
  int height = 0;
  int rays_per_cell = 0;
  SampleRule sample_rule = SampleRule::kCentreLine;
  bool x_major = true;

  bool operator==(const LayoutKey&) const = default;
};

std::size_t Bytes(const std::vector<AngleLayout>& layouts) {
  std::size_t bytes = 0;
  for (const AngleLayout& layout : layouts) {
    for (const PhaseLayout& phase : layout.phases) bytes += phase.steps.size() * sizeof(LayoutStep);
  }
  return bytes;
}

class LayoutCache {
 public:
  static LayoutCache& Instance() {
    // Never destroyed, like the buffer cache: a static object may still be computing.
    static auto* const cache = new LayoutCache();
    return *cache;
  }

  std::shared_ptr<const std::vector<AngleLayout>> Find(const LayoutKey& key) {
    const std::scoped_lock lock(mutex_);
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      if (it->key == key) {
        entries_.splice(entries_.begin(), entries_, it);  // most recently used first
        return it->layouts;
      }
    }
    return nullptr;
  }

  void Keep(LayoutKey key, std::shared_ptr<const std::vector<AngleLayout>> layouts) {
    const std::size_t bytes = Bytes(*layouts);
    if (bytes > kMaxBytes) return;
    const std::scoped_lock lock(mutex_);
    for (const Entry& entry : entries_) {
      if (entry.key == key) return;  // another thread built the same layouts meanwhile
    }
    entries_.push_front({std::move(key), std::move(layouts), bytes});
    bytes_ += bytes;
    while (bytes_ > kMaxBytes) {
      bytes_ -= entries_.back().bytes;
      entries_.pop_back();
    }
  }

  void Release() {
    const std::scoped_lock lock(mutex_);
    entries_.clear();
    bytes_ = 0;
  }

  std::size_t KeptBytes() {
    const std::scoped_lock lock(mutex_);
    return bytes_;
  }

 private:
  struct Entry {
    LayoutKey key;
    std::shared_ptr<const std::vector<AngleLayout>> layouts;
    std::size_t bytes;
  };
  // All beams of a 2000 x 2000 map at 200 beams take 38 MiB.
  static constexpr std::size_t kMaxBytes = kMaxCachedLayoutBytes;

  LayoutCache() = default;

  std::mutex mutex_;
  std::list<Entry> entries_;  // most recently used first
  std::size_t bytes_ = 0;
};

}  // namespace

std::shared_ptr<const std::vector<AngleLayout>> GroupLayouts(std::span<const int> group, int beams,
                                                             int width, int height,
                                                             const LayoutOptions& options,
                                                             bool x_major) {
  LayoutKey key{{group.begin(), group.end()}, beams,  width, height, options.rays_per_cell,
                options.sample_rule,          x_major};
  LayoutCache& cache = LayoutCache::Instance();
  if (auto kept = cache.Find(key)) return kept;
  // Built outside the lock: the two axis classes build theirs at the same time.
  auto layouts = std::make_shared<std::vector<AngleLayout>>();
  layouts->reserve(group.size());
  const double dtheta = kFullCircle / beams;
  for (const int j : group) {
    layouts->push_back(BuildAngleLayout(width, height, dtheta * j, options.rays_per_cell,
                                        options.sample_rule, x_major));
  }
  std::shared_ptr<const std::vector<AngleLayout>> built = std::move(layouts);
  cache.Keep(std::move(key), built);
  return built;
}

void ReleaseCachedLayouts() { LayoutCache::Instance().Release(); }

std::size_t CachedLayoutBytes() { return LayoutCache::Instance().KeptBytes(); }

}  // namespace fcmi::detail
