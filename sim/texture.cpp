// Textures: validation of descriptions, storage layout, clears, uploads and mip generation.
#include "texture.h"

#include <sys/mman.h>
#include <tbb/blocked_range.h>
#include <unistd.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <bit>
#include <cstdint>
#include <cstring>
#include <exception>
#include <string>

#include "common.h"
#include "texture_zeroing.h"

namespace tessera {

namespace {

std::atomic<bool> zero_on_first_touch{false};

// Zeroes [p, p + n) by dropping its whole pages (they come back zero-filled when touched) and writing
// the partial pages at both ends; false if the kernel refused, with nothing promised.
bool zero_by_dropping_pages(uint8_t* p, size_t n) {
  const uintptr_t page = uintptr_t(::sysconf(_SC_PAGESIZE));
  if (page == 0 || (page & (page - 1)) != 0) return false;
  const uintptr_t b = (uintptr_t(p) + page - 1) & ~(page - 1), e = (uintptr_t(p) + n) & ~(page - 1);
  if (e <= b) return false;
  if (::madvise(reinterpret_cast<void*>(b), e - b, MADV_DONTNEED) != 0) return false;
  std::memset(p, 0, b - uintptr_t(p));
  std::memset(reinterpret_cast<uint8_t*>(e), 0, uintptr_t(p) + n - e);
  return true;
}

constexpr uint32_t kMaxSizeTexels = 16384;  // Vulkan's common maxImageDimension2D
constexpr uint32_t kMaxLayers = 2048;       // Vulkan's guaranteed minimum maxImageArrayLayers
constexpr size_t kParallelGrainTexels = size_t(1) << 15;  // below this a level is cleared serially

// Runs body(begin, end) over [0, n); in parallel chunks of at least `grain` items when n is large.
// Each item is written by exactly one chunk, so results do not depend on the thread count.
template <class Body>
void for_chunks(size_t n, size_t grain, const Body& body) {
  if (n <= grain) {
    body(size_t(0), n);
    return;
  }
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, grain),
                    [&](const tbb::blocked_range<size_t>& r) { body(r.begin(), r.end()); });
}

// Fills `count` texels of N bytes at dst with one encoded texel; N fixed so memcpy becomes a store.
template <size_t N>
void fill_fixed(uint8_t* dst, size_t count, const uint8_t* texel) {
  for_chunks(count, kParallelGrainTexels, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) std::memcpy(dst + i * N, texel, N);
  });
}

void fill_texels(uint8_t* dst, size_t count, const uint8_t* texel, uint32_t texel_bytes) {
  switch (texel_bytes) {
    case 1: fill_fixed<1>(dst, count, texel); return;
    case 2: fill_fixed<2>(dst, count, texel); return;
    case 4: fill_fixed<4>(dst, count, texel); return;
    case 8: fill_fixed<8>(dst, count, texel); return;
    case 16: fill_fixed<16>(dst, count, texel); return;
    default: TESSERA_CHECK(false, "texel size is one of 1, 2, 4, 8, 16");
  }
}

std::string who(const TextureDesc& d) { return "texture '" + d.name + "'"; }

}  // namespace

uint32_t full_mip_count(uint32_t w, uint32_t h, uint32_t d) {
  // floor(log2(max(w, h, d))) + 1; a zero size counts as 1 so the answer is always >= 1.
  return uint32_t(std::bit_width(std::max({w, h, d, 1u})));
}

Texture::Texture(const TextureDesc& desc) : desc_(desc) {
  const std::string name = who(desc);
  if (size_t(desc.format) >= size_t(Format::Count))
    throw InputError(name + ": invalid format " + std::to_string(int(desc.format)));
  if (desc.width < 1 || desc.width > kMaxSizeTexels)
    throw InputError(name + ": width " + std::to_string(desc.width) + " is outside 1.." +
                     std::to_string(kMaxSizeTexels));
  if (desc.height < 1 || desc.height > kMaxSizeTexels)
    throw InputError(name + ": height " + std::to_string(desc.height) + " is outside 1.." +
                     std::to_string(kMaxSizeTexels));
  if (desc.layers < 1 || desc.layers > kMaxLayers)
    throw InputError(name + ": layers " + std::to_string(desc.layers) + " is outside 1.." +
                     std::to_string(kMaxLayers));
  if (desc.samples != 1 && desc.samples != 2 && desc.samples != 4 && desc.samples != 8)
    throw InputError(name + ": samples " + std::to_string(desc.samples) + " is not 1, 2, 4 or 8");
  if (desc.depth < 1 || desc.depth > kMaxSizeTexels)
    throw InputError(name + ": depth " + std::to_string(desc.depth) + " is outside 1.." + std::to_string(kMaxSizeTexels));
  if (desc.depth > 1 && (desc.layers != 1 || desc.samples != 1 || desc.cube))
    throw InputError(name + ": a 3D texture (depth " + std::to_string(desc.depth) +
                     ") has one layer and one sample and is not a cube");
  const uint32_t full = full_mip_count(desc.width, desc.height, desc.depth);
  if (desc.mip_levels == 0) desc_.mip_levels = full;
  if (desc_.mip_levels > full)
    throw InputError(name + ": mip_levels " + std::to_string(desc.mip_levels) + " exceeds the full chain of " +
                     std::to_string(full) + " for " + std::to_string(desc.width) + "x" +
                     std::to_string(desc.height));
  if (desc.samples > 1 && desc_.mip_levels != 1)
    throw InputError(name + ": a multisampled texture has 1 mip level, not " + std::to_string(desc_.mip_levels));
  if (desc.cube) {
    if (desc.width != desc.height)
      throw InputError(name + ": cube faces must be square, not " + std::to_string(desc.width) + "x" +
                       std::to_string(desc.height));
    if (desc.layers % 6 != 0)
      throw InputError(name + ": cube layers " + std::to_string(desc.layers) + " is not a multiple of 6");
    if (desc.samples != 1)  // as in Vulkan: cube-compatible images are single-sampled
      throw InputError(name + ": a cube texture cannot have " + std::to_string(desc.samples) + " samples");
  }

  bytes_ = format_info(desc.format).bytes;
  level_offset_.resize(desc_.mip_levels);
  size_t total = 0;
  for (uint32_t l = 0; l < desc_.mip_levels; ++l) {
    level_offset_[l] = total;
    total += level_size_bytes(l);
  }
  try {
    storage_.resize(total);  // uninitialised: zeroed below on all cores, which also spreads the page faults
  } catch (const std::exception&) {  // bad_alloc / length_error: the description asks for too much memory
    throw InputError(name + ": " + std::to_string(total) + " bytes of storage cannot be allocated");
  }
  constexpr size_t kZeroGrain = size_t(1) << 20;
  uint8_t* base = storage_.data();
  if (total >= (size_t(64) << 10) && zero_on_first_touch.load(std::memory_order_relaxed) && zero_by_dropping_pages(base, total))
    return;
  for_chunks(total, kZeroGrain, [&](size_t b, size_t e) { std::memset(base + b, 0, e - b); });
}

void set_texture_zero_on_first_touch(bool on) { zero_on_first_touch.store(on, std::memory_order_relaxed); }

size_t Texture::level_size_bytes(uint32_t level) const {
  TESSERA_CHECK(level < desc_.mip_levels, "mip level within the texture");
  return size_t(slices(level)) * width(level) * height(level) * desc_.samples * bytes_;
}

void Texture::clear_color(const glm::vec4& v, uint32_t level, int layer) {
  TESSERA_CHECK(level < desc_.mip_levels, "clear_color level within the texture");
  TESSERA_CHECK(layer < int(slices(level)), "clear_color layer within the level");
  TESSERA_CHECK(!is_depth_stencil(desc_.format), "clear_color on a colour texture (" + desc_.name + ")");
  uint8_t texel[16] = {};
  encode_color(desc_.format, v, texel);
  if (layer < 0) {
    fill_texels(data(level_offset_[level]), level_size_bytes(level) / bytes_, texel, bytes_);
    return;
  }
  const size_t texels = size_t(width(level)) * height(level) * desc_.samples;
  fill_texels(data(offset(level, uint32_t(layer), 0, 0)), texels, texel, bytes_);
}

void Texture::clear_depth_stencil(float depth, uint8_t stencil, bool depth_aspect, bool stencil_aspect) {
  const FormatInfo& info = format_info(desc_.format);
  TESSERA_CHECK(info.has_depth || info.has_stencil, "clear_depth_stencil on a depth/stencil texture (" +
                                                        desc_.name + ")");
  // Clears the whole resource (every level, layer and sample): depth targets have one level in practice.
  const bool write_depth = depth_aspect && info.has_depth;
  const bool write_stencil = stencil_aspect && info.has_stencil;
  if (!write_depth && !write_stencil) return;
  uint8_t* base = storage_.data();
  const size_t count = storage_.size() / bytes_;

  if (desc_.format == Format::D24S8 && !(write_depth && write_stencil)) {
    // One aspect of a combined format: keep the other aspect's bits of every texel.
    uint8_t d24[4] = {};
    encode_depth(Format::D24S8, depth, d24);  // low 24 bits; stencil byte 0
    for_chunks(count, kParallelGrainTexels, [&](size_t b, size_t e) {
      for (size_t i = b; i < e; ++i) {
        uint8_t* t = base + i * 4;
        if (write_depth) {
          std::memcpy(t, d24, 3);
        } else {
          t[3] = stencil;
        }
      }
    });
    return;
  }
  uint8_t texel[4] = {};
  if (write_depth) encode_depth(desc_.format, depth, texel);
  if (write_stencil) encode_stencil(desc_.format, stencil, texel);
  fill_texels(base, count, texel, bytes_);
}

void Texture::upload(uint32_t level, uint32_t layer, const void* texels, size_t bytes) {
  const std::string name = who(desc_);
  if (desc_.samples != 1)
    throw InputError(name + ": upload to a multisampled texture (" + std::to_string(desc_.samples) + " samples)");
  if (level >= desc_.mip_levels)
    throw InputError(name + ": upload to level " + std::to_string(level) + " of " +
                     std::to_string(desc_.mip_levels));
  if (layer >= slices(level))
    throw InputError(name + ": upload to layer " + std::to_string(layer) + " of " + std::to_string(slices(level)));
  const size_t expected = size_t(width(level)) * height(level) * bytes_;
  if (bytes != expected)
    throw InputError(name + ": upload of " + std::to_string(bytes) + " bytes to level " + std::to_string(level) +
                     ", expected " + std::to_string(expected));
  std::memcpy(data(offset(level, layer, 0, 0)), texels, bytes);
}

void Texture::generate_mips() {
  // 2D RGBA8 and RGBA8_SRGB (scene images): each channel decodes from its own byte, so a table of the
  // decoded floats and direct row pointers replace the per-texel format switch and offset arithmetic;
  // the sums and the encoder are the general loop's, so the bits are the same.
  const bool rgba8 = !is_3d() && desc_.samples == 1 && (desc_.format == Format::RGBA8 || desc_.format == Format::RGBA8_SRGB);
  float table[4][256];
  if (rgba8)
    for (uint32_t b = 0; b < 256; ++b) {
      uint8_t texel[16];  // as wide as any format's texel (the decoder's switch reads up to 16 bytes)
      std::memset(texel, int(b), sizeof texel);
      const glm::vec4 v = format_fast::decode(desc_.format, texel);
      for (int c = 0; c < 4; ++c) table[c][b] = v[c];
    }
  const format_fast::SrgbTable& srgb = format_fast::srgb_table();
  for (uint32_t level = 1; rgba8 && level < desc_.mip_levels; ++level) {
    const uint32_t sw = width(level - 1), sh = height(level - 1);
    const uint32_t dw = width(level), dh = height(level);
    const size_t rows = size_t(slices(level)) * dh;
    const size_t grain_rows = std::max<size_t>(1, kParallelGrainTexels / dw);
    for_chunks(rows, grain_rows, [&](size_t b, size_t e) {
      auto texel = [&](const uint8_t* p) { return glm::vec4(table[0][p[0]], table[1][p[1]], table[2][p[2]], table[3][p[3]]); };
      for (size_t r = b; r < e; ++r) {
        const uint32_t layer = uint32_t(r / dh), y = uint32_t(r % dh);
        const uint32_t y0 = 2 * y, y1 = std::min(2 * y + 1, sh - 1);
        const uint8_t* row0 = data(offset(level - 1, layer, 0, y0));
        const uint8_t* row1 = data(offset(level - 1, layer, 0, y1));
        uint8_t* out = data(offset(level, layer, 0, y));
        for (uint32_t x = 0; x < dw; ++x) {
          const uint32_t x0 = 2 * x, x1 = std::min(2 * x + 1, sw - 1);
          const glm::vec4 a = texel(row0 + 4 * x0), c = texel(row0 + 4 * x1);
          const glm::vec4 d = texel(row1 + 4 * x0), g = texel(row1 + 4 * x1);
          const glm::vec4 v = (((a + c) + d) + g) * 0.25f;
          if (desc_.format == Format::RGBA8) format_fast::encode_rgba8(v, out + 4 * x);
          else format_fast::encode_rgba8_srgb(srgb, v, out + 4 * x);
        }
      }
    });
  }
  for (uint32_t level = 1; !rgba8 && level < desc_.mip_levels; ++level) {
    const uint32_t sw = width(level - 1), sh = height(level - 1);
    const uint32_t dw = width(level), dh = height(level);
    const size_t rows = size_t(slices(level)) * dh;  // every (layer, row) of the new level is independent
    const size_t grain_rows = std::max<size_t>(1, kParallelGrainTexels / dw);
    const uint32_t sd = slices(level - 1);
    for_chunks(rows, grain_rows, [&](size_t b, size_t e) {
      for (size_t r = b; r < e; ++r) {
        const uint32_t layer = uint32_t(r / dh), y = uint32_t(r % dh);
        // A source dimension of 1 has no second row/column: clamp it (odd sizes drop the last one).
        const uint32_t y0 = 2 * y, y1 = std::min(2 * y + 1, sh - 1);
        // 3D: the two source slices of this slice, boxed like rows and columns.
        const uint32_t z0 = is_3d() ? 2 * layer : layer, z1 = is_3d() ? std::min(2 * layer + 1, sd - 1) : layer;
        for (uint32_t x = 0; x < dw; ++x) {
          const uint32_t x0 = 2 * x, x1 = std::min(2 * x + 1, sw - 1);
          const glm::vec4 a = load(level - 1, z0, x0, y0), c = load(level - 1, z0, x1, y0);
          const glm::vec4 d = load(level - 1, z0, x0, y1), g = load(level - 1, z0, x1, y1);
          // Fixed summation order, so every run gives the same bits.
          if (!is_3d()) {
            store(level, layer, x, y, 0, (((a + c) + d) + g) * 0.25f);
            continue;
          }
          const glm::vec4 a1 = load(level - 1, z1, x0, y0), c1 = load(level - 1, z1, x1, y0);
          const glm::vec4 d1 = load(level - 1, z1, x0, y1), g1 = load(level - 1, z1, x1, y1);
          store(level, layer, x, y, 0, ((((a + c) + d) + g) + (((a1 + c1) + d1) + g1)) * 0.125f);
        }
      }
    });
  }
}

}  // namespace tessera
