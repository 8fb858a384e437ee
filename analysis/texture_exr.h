// A texture level as an EXR image: the run's frame.exr and targets/. The targets are copied out of the
// device as stored bits while a pass ends (a memcpy per row) and converted only when written, on the
// write phase's parallel tasks; conversion gives exactly the values of a per-texel decode.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "image_io.h"
#include "sim/big_alloc.h"
#include "sim/texture.h"

namespace tessera {

// Sample 0 of every texel of one level and layer, as stored, rows tightly packed.
struct TexelCopy {
  Format format = Format::RGBA8;
  uint32_t width = 0, height = 0;
  std::vector<uint8_t, BigAllocatorNoInit<uint8_t>> bytes;
};

// Depth/stencil formats read level 0, layer 0 at the level's size, as the target capture always did.
TexelCopy copy_texels(const Texture& t, uint32_t level = 0, uint32_t layer = 0);

// Whether `c` holds what copy_texels(t, level, layer) would copy now (compared in place, no copy).
bool same_texels(const TexelCopy& c, const Texture& t, uint32_t level = 0, uint32_t layer = 0);

// Channels R, G, B, A (as many as the format stores; at least one), or Z and/or S for depth/stencil;
// `half`: as half bits (float_to_half of the decoded value). Formats whose channels are bytes or halves
// take a table or the stored bits; the others decode texel by texel.
ExrImage texels_to_exr(const TexelCopy& c, bool half);
// The file write_exr(path, texels_to_exr(c, type == Half), type) writes, converted strip by strip
// (write_exr_strips): no whole-image planes.
void write_texels_exr(const std::string& path, const TexelCopy& c, ExrPixel type);
// write_exr(path, texture_to_exr(t, level, layer, type == Half), type), strip by strip, reading the texels
// in place when the texture has one sample.
void write_texture_exr(const std::string& path, const Texture& t, ExrPixel type, uint32_t level = 0, uint32_t layer = 0);
// The same without a copy (textures with one sample: the texels are read in place).
ExrImage texture_to_exr(const Texture& t, uint32_t level = 0, uint32_t layer = 0, bool half = false);
// The reference: texel by texel through Texture::load / decode_depth (what the capture did before).
ExrImage texture_to_exr_per_texel(const Texture& t, uint32_t level = 0, uint32_t layer = 0, bool half = false);

}  // namespace tessera
