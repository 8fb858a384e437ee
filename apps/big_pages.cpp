// The tessera process's global operator new: blocks of 2 MiB and more are 2 MiB aligned and advised as
// transparent huge pages (the machine's THP mode is usually "madvise", so without the advice every
// 4 KiB page of a fresh block costs its own page fault: about 10 us each in a VM). A run touches
// hundreds of MB through std::vector outside the pipeline's BigAllocator (tinygltf's buffers and
// decoded images, the scene's images, EXR planes and half buffers, captured targets), and on
// DamagedHelmet at 1080p those faults were about a quarter of the process's CPU time. Memory freed here
// goes back to malloc as usual (aligned_alloc's blocks are released with free), so nothing else changes.
#include <malloc.h>
#include <sys/mman.h>

#include <cstdlib>
#include <new>

namespace {

// glibc gives every malloc above its mmap threshold (128 KiB, rising to at most 32 MiB as blocks are
// freed) a fresh mapping and unmaps it on free, so buffers made and freed again and again (stb's JPEG
// decode buffers, one per scene image; encoder scratch) fault in fresh pages each time. Serving blocks up
// to 32 MiB from the heaps and keeping freed memory there (trim above 256 MiB) lets the next block of a
// similar size reuse pages already faulted in. Only where memory comes from changes, never its contents.
const bool malloc_tuned = [] {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  return true;
}();

constexpr std::size_t kHuge = std::size_t(2) << 20;

void* allocate(std::size_t n) noexcept {
  if (n < kHuge) return std::malloc(n ? n : 1);
  const std::size_t rounded = (n + kHuge - 1) / kHuge * kHuge;
  if (rounded < n) return nullptr;  // overflow
  void* p = std::aligned_alloc(kHuge, rounded);
#ifdef MADV_HUGEPAGE
  if (p) madvise(p, rounded, MADV_HUGEPAGE);  // advice only: a no-op without THP
#endif
  return p;
}

void* allocate_or_throw(std::size_t n) {
  for (;;) {
    if (void* p = allocate(n)) return p;
    std::new_handler h = std::get_new_handler();
    if (!h) throw std::bad_alloc();
    h();
  }
}

}  // namespace

void* operator new(std::size_t n) { return allocate_or_throw(n); }
void* operator new[](std::size_t n) { return allocate_or_throw(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return allocate(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return allocate(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
