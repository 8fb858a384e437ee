// An allocator for the pipeline's large per-frame arrays (vertex outputs, set-up triangles, per-pixel
// counters, texture storage). Blocks of 2 MiB and more are 2 MiB aligned and advised as transparent huge
// pages: first-touch page faults are expensive (about 10 us each in a VM), and a 1M-triangle frame touches
// ~200 MB, so 4 KiB pages alone cost most of a cold frame.
#pragma once
#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <new>

namespace tessera {

inline void* big_allocate(size_t bytes) {
  constexpr size_t kHuge = size_t(2) << 20;
  if (bytes < kHuge) {
    void* p = std::malloc(bytes ? bytes : 1);
    if (!p) throw std::bad_alloc();
    return p;
  }
  const size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
  void* p = std::aligned_alloc(kHuge, rounded);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without THP it is a no-op
#endif
  return p;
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
  void deallocate(T* p, size_t) noexcept { std::free(p); }
  template <class U> bool operator==(const BigAllocator<U>&) const noexcept { return true; }
  template <class U> bool operator!=(const BigAllocator<U>&) const noexcept { return false; }
};

}  // namespace tessera
