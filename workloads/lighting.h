// The light loop shared by every lighting workload (forward, deferred, Forward+, clustered), so they
// evaluate the same lights in the same order and differ only in which lights they are given.
//
// Bindings: kBufLights holds GpuLight[n]; kBufLightCull holds the same lights' cull data as structure of
// arrays (x[n], y[n], z[n], range2[n], n padded to kLightCullPad, then the light count as uint32) so the
// range test runs vectorised over lights; directional and infinite lights have range2 = +inf.
#pragma once
#include <cstdint>
#include <vector>

#include "shading.h"
#include "sim/device.h"

namespace tessera {

enum LightCullBinding : int { kBufLightCull = 2 };
inline constexpr uint32_t kLightCullPad = 16;

struct LightSet {
  const GpuLight* lights = nullptr;
  const float* x = nullptr;  // x[i], y[i], z[i], range2[i]
  const float* y = nullptr;
  const float* z = nullptr;
  const float* range2 = nullptr;
  uint32_t count = 0;  // real lights (a frame without lights binds one placeholder, not counted)
  // Virtual addresses of the GpuLight records and of the cull arrays' x (for buffer read sinks).
  uint64_t lights_address = 0, cull_address = 0;
  uint32_t padded = 0;  // cull array length: y[i] is at cull_address + 4 * (padded + i)
};
// The lights bound at kBufLights / kBufLightCull of a draw or dispatch.
LightSet light_set(const ShaderResources& res);

// For tests: the light loop's range pre-test of lights base .. base + m - 1 (m <= 64; arrays padded to
// kLightCullPad) by one implementation: bit k of `range` when light k may reach p, of `front` when it
// may also light the surface. False when this build or CPU lacks the path. All must equal Scalar.
enum class PreTestPath { Scalar, Sse2, Avx512 };
bool light_pre_test(PreTestPath path, const LightSet& ls, uint32_t base, uint32_t m, const glm::vec3& p,
                    const glm::vec3& n, uint64_t& range, uint64_t& front);

// Radiance at `s` from lights list[0..n) (ascending indices), or from lights 0..n-1 when list is null.
// Sums in list order, so two lists that hold the same contributing lights give bit-identical results.
// Counts into `c`: lights_evaluated += n, lights_zero_contribution (evaluations that added nothing),
// lights_per_pixel_max, lit_fragments += 1, buffer_bytes_read (4 per list index, 16 per cull record,
// 64 per light record read). A light-volume shader (one light per fragment, summed by blending) passes
// volume = true: it counts light_volume_fragments instead of lit_fragments and the per-pixel maximum.
// `sink` (buffer_sink of the quad's sampling context), when given, receives every read's address:
// `list_address` is the list's (0: the list is not in a buffer, its reads are not reported).
glm::vec3 shade_lights(const LightSet& ls, const uint32_t* list, uint32_t n, const SurfacePoint& s, Counters& c,
                       bool volume = false, TexelSink* sink = nullptr, uint64_t list_address = 0);

// Per-frame light buffers of a workload: "lights" (GpuLight) and "light_cull" (SoA). Destroys the
// previous frame's pair; never empty (a zero-intensity light stands in for none, and is never listed).
struct LightBuffers {
  ResourceId lights = kNoResource, cull = kNoResource;
  uint32_t count = 0;  // real lights (0 when the frame has none)
  void bind(Bindings& b) const {
    b.buffers[kBufLights] = lights;
    b.buffers[kBufLightCull] = cull;
  }
};
void upload_lights(Device& dev, const std::vector<GpuLight>& lights, LightBuffers& buffers);

}  // namespace tessera
