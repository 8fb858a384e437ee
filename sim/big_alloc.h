// An allocator for the pipeline's large per-frame arrays (vertex outputs, set-up triangles, per-pixel
// counters, texture storage). Blocks of 2 MiB and more are 2 MiB aligned and advised as transparent huge
// pages: first-touch page faults are expensive (about 10 us per 4 KiB page in a VM, and a 2 MiB huge page
// costs a 2 MiB clear), and a 1M-triangle frame touches ~200 MB, so 4 KiB pages alone cost most of a cold
// frame. Freed large blocks are kept in a process-wide cache (up to kBigCacheBytes) and handed out again
// for the same rounded size, so render targets, pixel-count planes and vertex arrays made anew by a new
// Device or frame do not fault their pages in again. A reused block holds old bytes: every user here is a
// std::vector, which constructs (writes) its elements itself, so nothing relies on zeroed memory.
#pragma once
#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <mutex>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace tessera {

namespace big_alloc_detail {

constexpr size_t kHuge = size_t(2) << 20;
constexpr size_t kBigCacheBytes = size_t(512) << 20;

inline size_t rounded_size(size_t bytes) { return (bytes + kHuge - 1) / kHuge * kHuge; }

struct BlockCache {
  std::mutex mutex;
  std::vector<std::pair<size_t, void*>> blocks;  // (rounded size, block), most recently freed last
  size_t bytes = 0;

  void* take(size_t rounded) {
    std::lock_guard<std::mutex> lock(mutex);
    for (size_t i = blocks.size(); i-- > 0;) {
      if (blocks[i].first != rounded) continue;
      void* p = blocks[i].second;
      blocks.erase(blocks.begin() + std::ptrdiff_t(i));
      bytes -= rounded;
      return p;
    }
    return nullptr;
  }
  bool give(size_t rounded, void* p) {
    std::lock_guard<std::mutex> lock(mutex);
    if (bytes + rounded > kBigCacheBytes) return false;
    try {
      blocks.emplace_back(rounded, p);
    } catch (...) {  // no memory for the bookkeeping: free the block instead
      return false;
    }
    bytes += rounded;
    return true;
  }
};

// Never destroyed: vectors with static storage duration may free blocks during exit.
inline BlockCache& block_cache() {
  static BlockCache* cache = new BlockCache;
  return *cache;
}

}  // namespace big_alloc_detail

inline void* big_allocate(size_t bytes) {
  using namespace big_alloc_detail;
  if (bytes < kHuge) {
    void* p = std::malloc(bytes ? bytes : 1);
    if (!p) throw std::bad_alloc();
    return p;
  }
  const size_t rounded = rounded_size(bytes);
  if (void* p = block_cache().take(rounded)) return p;
  void* p = std::aligned_alloc(kHuge, rounded);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without THP it is a no-op
#endif
  return p;
}

// `bytes` is the size passed to big_allocate.
inline void big_free(void* p, size_t bytes) noexcept {
  using namespace big_alloc_detail;
  if (!p) return;
  if (bytes >= kHuge && block_cache().give(rounded_size(bytes), p)) return;
  std::free(p);
}

template <class T>
struct BigAllocator {
  using value_type = T;
  BigAllocator() noexcept = default;
  template <class U> BigAllocator(const BigAllocator<U>&) noexcept {}
  T* allocate(size_t n) {
    if (n > size_t(-1) / sizeof(T)) throw std::bad_alloc();
    return static_cast<T*>(big_allocate(n * sizeof(T)));
  }
  void deallocate(T* p, size_t n) noexcept { big_free(p, n * sizeof(T)); }
  template <class U> bool operator==(const BigAllocator<U>&) const noexcept { return true; }
  template <class U> bool operator!=(const BigAllocator<U>&) const noexcept { return false; }
};

// As BigAllocator, but a vector's resize leaves new elements uninitialised (for storage its owner fills
// at once, e.g. in parallel: a serial value-initialisation would take the first-touch page faults of a
// whole texture on one thread).
template <class T>
struct BigAllocatorNoInit : BigAllocator<T> {
  using value_type = T;
  template <class U> struct rebind { using other = BigAllocatorNoInit<U>; };
  BigAllocatorNoInit() noexcept = default;
  template <class U> BigAllocatorNoInit(const BigAllocatorNoInit<U>&) noexcept {}
  template <class U> void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) { ::new (static_cast<void*>(p)) U; }
  template <class U, class... Args> void construct(U* p, Args&&... args) { ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...); }
};

}  // namespace tessera
