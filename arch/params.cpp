// The declaration of every architecture parameter: key, type, unit, default, range and doc. Defaults
// describe a neutral immediate-mode GPU; presets (arch/presets/*.toml) override them with sourced values.
#include "config.h"

namespace tessera {

namespace {

ParamSpec I(const char* key, const char* unit, int64_t def, double lo, double hi, const char* doc) {
  return {key, ParamType::Int, unit, std::to_string(def), lo, hi, {}, doc};
}
ParamSpec F(const char* key, const char* unit, double def, double lo, double hi, const char* doc) {
  std::string d = std::to_string(def);
  return {key, ParamType::Float, unit, d, lo, hi, {}, doc};
}
ParamSpec B(const char* key, bool def, const char* doc) { return {key, ParamType::Bool, "", def ? "true" : "false", 0, 0, {}, doc}; }
ParamSpec C(const char* key, const char* def, std::vector<std::string> choices, const char* doc) {
  return {key, ParamType::Choice, "", def, 0, 0, std::move(choices), doc};
}

}  // namespace

const std::vector<ParamSpec>& arch_params() {
  static const std::vector<ParamSpec> params = {
      // Organisation and model fidelity.
      C("model.kind", "imr", {"imr", "tbr", "tbdr"}, "pipeline organisation: immediate-mode, tile-based, tile-based deferred"),
      C("model.fidelity", "fast", {"fast", "detailed", "sampled"},
        "fast: per-tile/per-pass aggregates (footprints, reuse estimates); detailed: set-associative LRU simulation of every texel and pixel-line access; sampled: detailed texture caches on a stratified sample of cost tiles, fast on the rest, extrapolated with a 95% interval (docs/fidelity.md)"),
      F("model.sampling_rate", "", 0.1, 0.001, 1,
        "model.fidelity = sampled: share of each stratum's cost tiles (primitives x overdraw) whose texture reads run through the detailed caches (at least 2 per stratum; 1 = detailed)"),
      I("model.sampling_seed", "", 1, 0, 2147483647, "model.fidelity = sampled: seed of the tiles sampled (with the frame and pass index)"),
      F("model.draw_sampling_rate", "", 0, 0, 1,
        "model.fidelity = sampled: share of each stratum's draws (log2 primitive count) whose render-target touches run through the IMR's detailed ROP caches and L2, extrapolated with a 95% interval (at least 2 per stratum; 0 = every draw, as detailed)"),
      // What the observer events do not carry (used when the caller does not pass draws to on_draw).
      I("model.default_fs_alu_ops", "ops/invocation", 64, 0, 1000000, "fragment shader ALU ops when the draw's ShaderCost is unknown (Tessera assumption)"),
      I("model.default_per_light_alu_ops", "ops/light", 40, 0, 1000000, "ALU ops per light evaluation when unknown (Tessera assumption)"),
      I("model.default_vs_alu_ops", "ops/vertex", 48, 0, 1000000, "vertex shader ALU ops when unknown (Tessera assumption)"),
      I("model.default_cs_alu_ops", "ops/invocation", 64, 0, 1000000, "compute shader ALU ops per invocation of a pass no dispatch event describes (Tessera assumption)"),
      I("model.default_vertex_input_bytes", "B/vertex", 32, 0, 1024, "vertex attributes fetched per shaded vertex when unknown (position, normal, uv)"),
      I("model.default_varying_floats", "floats", 8, 0, 64, "vertex outputs besides the position when unknown"),
      // Shader cores.
      F("core.clock_mhz", "MHz", 1500, 1, 10000, "GPU clock"),
      I("core.shader_cores", "cores", 8, 1, 1024, "shader cores (SMs, CUs, Mali cores)"),
      I("core.fp32_fma_per_clk", "FMA/clk/core", 128, 1, 65536, "FP32 fused multiply-adds per clock per core"),
      F("core.pixels_per_clk", "px/clk/core", 4, 0.125, 1024, "pixels blended and written per clock per core (ROP/blend rate)"),
      F("core.texels_per_clk", "texels/clk/core", 8, 0.125, 1024, "bilinear texels filtered per clock per core"),
      I("core.warp_lanes", "lanes", 32, 1, 128, "threads per warp/wave: a tile's quads issue in whole warps"),
      // Occupancy (issue 14 item 5): the warps a core keeps resident hide memory latency. Resident warps =
      // min(max_threads / warp_lanes, register_file_bytes / (registers_per_thread x 4 B x warp_lanes)).
      I("core.max_threads", "threads/core", 2048, 1, 1048576,
        "threads resident on a core at once (its warp slots x core.warp_lanes): the occupancy limit without register pressure"),
      I("core.register_file_bytes", "B/core", 262144, 1024, 67108864,
        "register file of a core, shared by its resident threads"),
      I("core.registers_per_thread", "registers", 32, 1, 1024,
        "32-bit registers a shader thread holds (Tessera's shaders declare none; 32, the most a Valhall shader uses at full occupancy, is a Tessera assumption)"),
      I("core.work_block_px", "px", 32, 8, 64,
        "side of the screen block one core shades at a time (a power of two): an IMR's unit of work and, cut with the tile, the texture cache's reuse domain (Tessera assumption)"),
      // Fixed function.
      F("raster.primitives_per_clk", "prims/clk", 2, 0.0625, 64, "triangle setup rate of the whole GPU"),
      F("raster.pixels_per_clk", "px/clk", 64, 1, 4096, "rasterizer coverage rate of the whole GPU"),
      F("zs.samples_per_clk", "samples/clk", 128, 1, 8192, "depth/stencil test rate of the whole GPU"),
      B("zs.early_z", true, "depth/stencil test before shading when the shader allows it"),
      B("zs.hiz", false, "hierarchical Z rejection of whole blocks before early Z"),
      I("zs.hiz_block_px", "px", 8, 2, 64, "side of a Hi-Z block"),
      C("hsr.mode", "none", {"none", "fpk", "hsr", "lrz"},
        "hidden-surface removal: Mali forward pixel kill, PowerVR/Apple order-independent HSR, Adreno low-resolution Z"),
      F("hsr.fpk_kill_fraction", "", 0.5, 0, 1,
        "share of an opaque pixel's overdraw (fragments later covered) that FPK kills while still queued (Tessera assumption)"),
      I("hsr.fpk_queue_depth", "quads", 256, 1, 65536,
        "FPK: a quad is killed when a later opaque quad of the same tile covers it within this many quads (of the order of the quads a core keeps in flight between early ZS and the end of shading; Tessera assumption)"),
      I("hsr.lrz_block_px", "px", 8, 2, 64, "side of an LRZ block (Adreno: 8)"),
      // Tiling (TBR/TBDR).
      C("tile.sizing", "fixed", {"fixed", "panfrost", "asahi", "turnip"},
        "how the tile size follows the attachments' bytes per pixel: fixed, or a driver's rule"),
      I("tile.width_px", "px", 16, 2, 4096, "tile width (fixed sizing), or an upper bound on the driver rule's tile width"),
      I("tile.height_px", "px", 16, 2, 4096, "tile height (fixed sizing), or an upper bound on the driver rule's tile height"),
      I("tile.buffer_bytes", "B", 16384, 256, 67108864,
        "on-chip tile buffer (Panfrost: the whole tib, half of it per tile so tiles pipeline; Asahi: bytes per tile)"),
      I("tile.budget_bits_per_pixel", "bit/px", 128, 8, 8192, "colour storage per pixel at the full tile size"),
      F("tile.overhead_cycles", "cycles", 0, 0, 1000000,
        "fixed cost of rendering one tile on its core (tile start, clear and write-back set-up; Tessera assumption)"),
      C("tile.order", "raster", {"raster", "morton", "hilbert"},
        "the order the fragment phase walks the tiles in, as the detailed fidelity's caches see it (texture L2 replay, binned-data reads): raster = row-major, morton = Z-order (Morton 1966), hilbert = Hilbert curve; vendors do not document theirs, every preset keeps raster (Tessera assumption)"),
      B("tile.per_core", true,
        "each core renders whole tiles in its own tile buffer (Mali, PowerVR/Apple); false: one tile memory for the GPU (Adreno GMEM), bins one after another over all cores"),
      I("gmem.bytes", "B", 0, 0, 67108864, "Adreno GMEM size (turnip sizing); 0 without GMEM"),
      I("gmem.ccu_count", "CCUs", 2, 0, 64, "colour cache units that reserve part of GMEM"),
      F("gmem.ccu_reserved_fraction", "", 0.125, 0, 1,
        "fraction of 64 KiB per CCU that turnip's AVOID_CCU layout leaves to the CCU colour cache (a resolve the blit path cannot do)"),
      I("gmem.vpc_attr_buf_bytes", "B/CCU", 0, 0, 16777216,
        "GMEM per CCU kept for the VPC attribute buffer in every layout (a7xx gen3 such as A750: 49152; 0 on A740)"),
      I("gmem.tile_align_w_px", "px", 32, 1, 1024, "bin width alignment"),
      I("gmem.tile_align_h_px", "px", 16, 1, 1024, "bin height alignment"),
      I("gmem.tile_max_w_px", "px", 1024, 1, 16384, "largest bin width"),
      I("gmem.tile_max_h_px", "px", 1008, 1, 16384, "largest bin height"),
      I("gmem.vsc_pipes", "pipes", 32, 1, 64, "visibility stream pipes"),
      B("gmem.sysmem_autotune", false, "choose sysmem (direct) rendering per pass by the autotune inequality"),
      // Geometry and binning.
      C("geometry.mode", "full", {"full", "idvs", "dvs", "visibility_stream"},
        "vertex shading: full before binning (PowerVR/Apple), IDVS (positions first, varyings for survivors: Mali), DVS (varyings deferred), "
        "visibility_stream (Adreno: positions in binning, a bit stream of bins per primitive, the vertex shader run again per bin)"),
      I("geometry.varying_bytes_per_component", "B", 4, 2, 4,
        "bytes per varying component written to memory: 4 (fp32, highp: what Tessera's shaders declare) or 2 (fp16: Mali stores mediump varyings at half size, Arm Best Practices 101897)"),
      C("geometry.tiler", "flat", {"flat", "hierarchical"}, "binning structure"),
      F("geometry.tiler_primitives_per_clk", "prims/clk", 1, 0.0625, 64, "binning rate"),
      B("geometry.overlaps_fragments", false,
        "the binning (vertex and tiler) work of a render pass runs while the previous render pass's fragments shade, so it hides behind them (Mali: separate vertex/tiler and fragment job slots; PowerVR/Apple: TA of one render beside the 3D of the previous; Adreno: the binning pass runs in the command stream before its bins)"),
      I("geometry.parameter_buffer_bytes", "B", 67108864, 65536, 4294967296, "parameter buffer capacity before a partial render"),
      I("geometry.vertex_cache_entries", "vertices", 32, 1, 1024,
        "post-transform vertex cache: a FIFO of this many vertices run on each draw's index stream (32: the functional pipeline's own count; Tessera assumption, vendors do not document theirs)"),
      // Compression and elimination.
      C("compression.colour", "none", {"none", "dcc", "afbc", "ubwc", "agx"}, "framebuffer colour compression (agx: Apple 16x16 tiles of 8x4 subtiles)"),
      C("compression.depth", "none", {"none", "plane", "ubwc", "agx"}, "depth compression"),
      B("compression.fast_clear", true, "clears write metadata, not pixels"),
      B("compression.transaction_elimination", false, "skip writing tiles whose CRC matches the previous frame's"),
      I("compression.te_block_px", "px", 16, 4, 64, "side of a transaction-elimination CRC block"),
      I("compression.te_signature_bytes", "B/block", 8, 0, 64,
        "signature stored per transaction-elimination block, read (the previous frame's) and written at every store (Panfrost's checksum buffer beside the surface: 8 B per 16x16 tile, pan_layout.c; Tessera default)"),
      // Caches.
      I("cache.texture_bytes", "B", 32768, 1024, 16777216, "texture (L1) cache per core"),
      I("cache.texture_line_bytes", "B", 64, 16, 1024, "texture cache line"),
      I("cache.texture_ways", "ways", 4, 1, 64, "texture cache associativity"),
      I("cache.l2_bytes", "B", 2097152, 16384, 1073741824, "last-level (L2) cache"),
      I("cache.l2_line_bytes", "B", 64, 16, 1024, "L2 line"),
      I("cache.l2_ways", "ways", 16, 1, 64, "L2 associativity"),
      I("cache.l2_latency_cycles", "cycles", 200, 0, 100000,
        "load-to-use latency of an L2 hit seen by a shader (a DRAM miss adds dram.latency_ns); 200: of the order of the 188-193 cycles microbenchmarks measure on Volta/Turing (Jia et al. 2018, 2019), a Tessera assumption elsewhere"),
      I("cache.colour_bytes", "B", 16384, 0, 16777216, "ROP colour cache per ROP partition (IMR)"),
      I("cache.rop_partitions", "partitions", 1, 1, 256, "ROP partitions, each with its own colour and depth cache (IMR)"),
      I("cache.depth_bytes", "B", 16384, 0, 16777216, "ROP depth cache per ROP partition (IMR)"),
      I("cache.rop_line_bytes", "B", 64, 16, 1024, "ROP colour/depth cache line (a line holds a compact block of pixels)"),
      I("cache.rop_ways", "ways", 8, 1, 64, "ROP colour/depth cache associativity"),
      // Memory and energy.
      F("dram.bandwidth_gbps", "GB/s", 272, 0.1, 100000, "DRAM bandwidth"),
      F("dram.latency_ns", "ns", 300, 1, 100000, "DRAM access latency"),
      F("dram.efficiency", "", 0.8, 0.05, 1,
        "share of the peak bandwidth DRAM sustains (refresh, bank conflicts, read/write turnarounds; Tessera assumption)"),
      F("energy.dram_pj_per_bit", "pJ/bit", 14, 0, 1000, "DRAM access energy (GDDR/DDR about 14, LPDDR4 13-14)"),
      F("energy.sram_read_pj_per_bit", "pJ/bit", 0.035, 0, 100, "on-chip SRAM read (CACTI, 28 nm)"),
      F("energy.sram_write_pj_per_bit", "pJ/bit", 0.045, 0, 100, "on-chip SRAM write (CACTI, 28 nm)"),
  };
  static const std::vector<ParamSpec> annotated = annotate_params(params);  // kinds and deprecations: config.cpp
  return annotated;
}

const ParamSpec* find_param(const std::string& key) {
  for (const ParamSpec& p : arch_params())
    if (p.key == key) return &p;
  return nullptr;
}

}  // namespace tessera
