// GPU resources of the functional pipeline: textures (2D, arrays, cube maps, mip chains, MSAA) and buffers.
// Storage holds the encoded bits of the format, so every read sees the format's precision.
#pragma once
#include <algorithm>
#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "big_alloc.h"
#include "format.h"

namespace tessera {

struct TextureDesc {
  std::string name;
  Format format = Format::RGBA8;
  uint32_t width = 1, height = 1;
  uint32_t mip_levels = 1;   // 0 = full chain down to 1x1
  uint32_t layers = 1;       // array layers; 6 per cube
  uint32_t samples = 1;      // 1, 2, 4 or 8
  bool cube = false;
  uint32_t depth = 1;        // > 1: a 3D texture of this many slices (one layer, one sample)
};

// Number of levels in a full mip chain for a w x h (x d) image.
uint32_t full_mip_count(uint32_t w, uint32_t h, uint32_t d = 1);

class Texture {
 public:
  Texture() = default;
  explicit Texture(const TextureDesc& desc);  // throws InputError on impossible descriptions

  const TextureDesc& desc() const { return desc_; }
  Format format() const { return desc_.format; }
  uint32_t width(uint32_t level = 0) const { return std::max(1u, desc_.width >> level); }
  uint32_t height(uint32_t level = 0) const { return std::max(1u, desc_.height >> level); }
  uint32_t depth(uint32_t level = 0) const { return std::max(1u, desc_.depth >> level); }
  bool is_3d() const { return desc_.depth > 1; }
  uint32_t levels() const { return desc_.mip_levels; }
  uint32_t layers() const { return desc_.layers; }
  // Layers of a 2D texture, or slices of a 3D texture's level: what `layer` indexes in offset().
  uint32_t slices(uint32_t level) const { return is_3d() ? depth(level) : desc_.layers; }
  uint32_t samples() const { return desc_.samples; }
  uint32_t texel_bytes() const { return bytes_; }

  // Layout of a level: [layer][y][x][sample], tightly packed; a 3D texture's level is [slice][y][x].
  // Offsets are into the whole resource, so base_address() + offset is the texel's virtual GPU address
  // seen by cache models.
  size_t offset(uint32_t level, uint32_t layer, uint32_t x, uint32_t y, uint32_t sample = 0) const {
    return level_offset_[level] +
           (((size_t(layer) * height(level) + y) * width(level) + x) * desc_.samples + sample) * bytes_;
  }
  uint8_t* data(size_t off) { return storage_.data() + off; }
  const uint8_t* data(size_t off) const { return storage_.data() + off; }
  size_t size_bytes() const { return storage_.size(); }
  size_t level_size_bytes(uint32_t level) const;

  uint64_t base_address() const { return base_address_; }
  void set_base_address(uint64_t a) { base_address_ = a; }
  void set_name(const std::string& name) { desc_.name = name; }

  // Colour access (decode/encode through the format).
  glm::vec4 load(uint32_t level, uint32_t layer, uint32_t x, uint32_t y, uint32_t sample = 0) const {
    return format_fast::decode(desc_.format, data(offset(level, layer, x, y, sample)));
  }
  void store(uint32_t level, uint32_t layer, uint32_t x, uint32_t y, uint32_t sample, const glm::vec4& v) {
    encode_color(desc_.format, v, data(offset(level, layer, x, y, sample)));
  }
  // Depth/stencil access.
  float load_depth(uint32_t x, uint32_t y, uint32_t sample = 0, uint32_t layer = 0) const {
    return decode_depth(desc_.format, data(offset(0, layer, x, y, sample)));
  }

  // Fill every texel of a level (all layers and samples) with a value: clears.
  void clear_color(const glm::vec4& v, uint32_t level = 0, int layer = -1);  // layer -1: every layer of the level
  void clear_depth_stencil(float depth, uint8_t stencil, bool depth_aspect = true, bool stencil_aspect = true);

  // Upload tightly packed texels of one level/layer (3D: slice) in this texture's format (samples must be 1).
  void upload(uint32_t level, uint32_t layer, const void* texels, size_t bytes);
  // Box-filter every level from level 0 in linear space (sRGB decoded first), per layer (3D: 2x2x2 boxes).
  void generate_mips();

 private:
  TextureDesc desc_;
  uint32_t bytes_ = 0;
  std::vector<size_t> level_offset_;
  std::vector<uint8_t, BigAllocatorNoInit<uint8_t>> storage_;  // zeroed in parallel by the constructor
  uint64_t base_address_ = 0;
};

struct Buffer {
  std::string name;
  std::vector<uint8_t> bytes;
  uint64_t base_address = 0;
};

}  // namespace tessera
