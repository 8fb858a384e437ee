// How new textures are zeroed (sim/texture.cpp), process-wide. Default: on all cores at construction,
// which faults the pages in at once. With zero-on-first-touch, the page-aligned interior of a texture's
// storage is handed back to the kernel instead (MADV_DONTNEED: anonymous private memory then reads as
// zero-fill-on-demand pages), so it costs nothing until a texel is written or read. `tessera recost`
// turns it on: it creates every recorded texture at its size but a pass costed from fast inputs reads no
// texel. Either way every texel reads as zero until written, so nothing a texture holds changes.
#pragma once

namespace tessera {

void set_texture_zero_on_first_touch(bool on);

}  // namespace tessera
