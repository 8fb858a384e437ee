#include "post.h"

#include <algorithm>
#include <bit>
#include <cmath>
#if defined(__AVX__)
#include <immintrin.h>
#endif

#include "sim/sampler.h"

namespace tessera {

glm::vec3 tonemap_aces_hill(glm::vec3 x) {
  x /= 0.6f;
  // Rows of the published matrices (sRGB -> ACES-ish fitted space and back).
  const glm::vec3 in0(0.59719f, 0.35458f, 0.04823f), in1(0.07600f, 0.90834f, 0.01566f), in2(0.02840f, 0.13383f, 0.83777f);
  const glm::vec3 out0(1.60475f, -0.53108f, -0.07367f), out1(-0.10208f, 1.10813f, -0.00605f), out2(-0.00327f, -0.07276f, 1.07602f);
  glm::vec3 v(glm::dot(in0, x), glm::dot(in1, x), glm::dot(in2, x));
  glm::vec3 a = v * (v + 0.0245786f) - 0.000090537f;
  glm::vec3 b = v * (0.983729f * v + 0.4329510f) + 0.238081f;
  v = a / b;
  glm::vec3 o(glm::dot(out0, v), glm::dot(out1, v), glm::dot(out2, v));
  return glm::clamp(o, 0.0f, 1.0f);
}

namespace {

// Vertex index -> one triangle covering the viewport; uv (0,0) at the top-left.
class FullscreenVS final : public VertexShader {
 public:
  const char* name() const override { return "fullscreen.vs"; }
  int varying_count() const override { return 2; }
  ShaderCost cost() const override { return {8, 0, 2, 0}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override {
    float x = float((in.vertex_index << 1) & 2), y = float(in.vertex_index & 2);
    out.clip = glm::vec4(x * 2.0f - 1.0f, 1.0f - y * 2.0f, 0.0f, 1.0f);
    out.varyings[0] = x;
    out.varyings[1] = y;
  }
};


#if defined(__FMA__) && defined(__AVX__)
// tonemap_aces_hill on four pixels at once, bit-identical to the scalar function as this build compiles
// it: GCC contracts a*b+c into FMA (-ffp-contract=fast), so every dot product and polynomial below is
// the FMA chain the scalar code becomes (checked against it on 8e7 random inputs, NaN/Inf included).
// Min/max operand order keeps glm::clamp's NaN propagation.
inline __m128 dot3_fma(__m128 x, __m128 y, __m128 z, float cx, float cy, float cz) {
  return _mm_fmadd_ps(z, _mm_set1_ps(cz), _mm_fmadd_ps(y, _mm_set1_ps(cy), _mm_mul_ps(x, _mm_set1_ps(cx))));
}
inline void tonemap_aces_hill4(__m128 rgb[3]) {
  const __m128 k = _mm_set1_ps(0.6f);
  const __m128 x = _mm_div_ps(rgb[0], k), y = _mm_div_ps(rgb[1], k), z = _mm_div_ps(rgb[2], k);
  __m128 v[3] = {dot3_fma(x, y, z, 0.59719f, 0.35458f, 0.04823f), dot3_fma(x, y, z, 0.07600f, 0.90834f, 0.01566f),
                 dot3_fma(x, y, z, 0.02840f, 0.13383f, 0.83777f)};
  for (int c = 0; c < 3; ++c) {
    const __m128 a = _mm_fmadd_ps(v[c], _mm_add_ps(v[c], _mm_set1_ps(0.0245786f)), _mm_set1_ps(-0.000090537f));
    const __m128 b = _mm_fmadd_ps(v[c], _mm_fmadd_ps(_mm_set1_ps(0.983729f), v[c], _mm_set1_ps(0.4329510f)),
                                  _mm_set1_ps(0.238081f));
    v[c] = _mm_div_ps(a, b);
  }
  const __m128 o[3] = {dot3_fma(v[0], v[1], v[2], 1.60475f, -0.53108f, -0.07367f),
                       dot3_fma(v[0], v[1], v[2], -0.10208f, 1.10813f, -0.00605f),
                       dot3_fma(v[0], v[1], v[2], -0.00327f, -0.07276f, 1.07602f)};
  for (int c = 0; c < 3; ++c) rgb[c] = _mm_min_ps(_mm_set1_ps(1.0f), _mm_max_ps(_mm_setzero_ps(), o[c]));
}
#define TESSERA_TONEMAP4 1
#endif

class TonemapFS final : public FragmentShader {
 public:
  const char* name() const override { return "tonemap.aces_hill"; }
  ShaderCost cost() const override { return {40, 0, 0, 0}; }
  void run(FragmentQuad& q) const override {
    const float exposure = q.res->u<TonemapUniforms>().exposure;
    const Texture& hdr = *q.res->textures[0];
    // The four texels (the clamped pixel is always inside level 0) decoded in place, counted, and
    // reported to a texel observer as one batch in lane order.
    glm::vec4 c[4];
    uint64_t addresses[4];
    for (int lane = 0; lane < 4; ++lane) {
      const uint32_t x = uint32_t(std::min<int>(q.x + (lane & 1), int(hdr.width()) - 1));
      const uint32_t y = uint32_t(std::min<int>(q.y + (lane >> 1), int(hdr.height()) - 1));
      const size_t offset = hdr.offset(0, 0, x, y, 0);
      const uint8_t* texel = hdr.data(offset);
      c[lane] = format_fast::decode(hdr.format(), texel);
      addresses[lane] = hdr.base_address() + offset;
    }
    q.sampling->texel_fetches += 4;
    if (q.sampling->sink) q.sampling->sink->on_texels(addresses, 4, hdr.texel_bytes());
#ifdef TESSERA_TONEMAP4
    // The four lanes as channel vectors: exposure, Inf -> 1e4 and NaN -> 0, max(0), tone map.
    const __m128 inf = _mm_set1_ps(INFINITY), e = _mm_set1_ps(exposure);
    const __m128 sign = _mm_set1_ps(-0.0f);
    __m128 rgb[3];
    __m128 nonfinite = _mm_setzero_ps();
    for (int ch = 0; ch < 3; ++ch) {
      __m128 v = _mm_mul_ps(_mm_setr_ps(c[0][ch], c[1][ch], c[2][ch], c[3][ch]), e);
      const __m128 is_inf = _mm_cmpeq_ps(_mm_andnot_ps(sign, v), inf), is_nan = _mm_cmpunord_ps(v, v);
      nonfinite = _mm_or_ps(nonfinite, _mm_or_ps(is_inf, is_nan));
      v = _mm_blendv_ps(v, _mm_set1_ps(1e4f), is_inf);
      v = _mm_blendv_ps(v, _mm_setzero_ps(), is_nan);
      // Finite values past 1e4 saturate the curve already, but past ~1e19 its v * v overflows to NaN.
      v = _mm_min_ps(v, _mm_set1_ps(1e4f));
      rgb[ch] = _mm_max_ps(_mm_setzero_ps(), v);  // (0 > v) ? 0 : v, as glm::max(v, 0) for non-NaN v
    }
    const uint32_t sanitised = uint32_t(_mm_movemask_ps(nonfinite)) & q.live;
    if (sanitised && q.counters) q.counters->nonfinite_pixels += uint64_t(std::popcount(sanitised));
    tonemap_aces_hill4(rgb);
    alignas(16) float out[3][4];
    for (int ch = 0; ch < 3; ++ch) _mm_store_ps(out[ch], rgb[ch]);
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(out[0][lane], out[1][lane], out[2][lane], 1.0f);
#else
    for (int lane = 0; lane < 4; ++lane) {
      glm::vec3 rgb = glm::vec3(c[lane]) * exposure;
      // Inf and NaN from an overflowing HDR target must not poison the display image.
      bool sanitised = false;
      for (int i = 0; i < 3; ++i)
        if (!std::isfinite(rgb[i])) {
          rgb[i] = std::isnan(rgb[i]) ? 0.0f : 1e4f;
          sanitised = true;
        }
      if (sanitised && (q.live >> lane & 1) && q.counters) ++q.counters->nonfinite_pixels;
      // Finite values past 1e4 saturate the curve already, but past ~1e19 its v * v overflows to NaN.
      for (int i = 0; i < 3; ++i) rgb[i] = std::min(rgb[i], 1e4f);
      q.color[0][lane] = glm::vec4(tonemap_aces_hill(glm::max(rgb, 0.0f)), 1.0f);
    }
#endif
  }
};

}  // namespace

const FragmentShader* tonemap_aces_hill_fs() {
  static const TonemapFS fs;
  static const bool r = (register_shader(&fs), true);
  (void)r;
  return &fs;
}
namespace {
// Registered at start-up so a replay finds it by name.
const bool tonemap_registered = (tonemap_aces_hill_fs(), true);
}  // namespace

const VertexShader* fullscreen_vs() {
  static const FullscreenVS vs;
  static const bool r = (register_shader(&vs), true);
  (void)r;
  return &vs;
}
namespace {
const bool fullscreen_registered = (fullscreen_vs(), true);
}

void draw_fullscreen(Device& dev, const FragmentShader* fs, const Bindings& b, const std::string& label) {
  DrawCommand cmd;
  cmd.pipeline.vs = fullscreen_vs();
  cmd.pipeline.fs = fs;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.pipeline.depth_stencil.depth_test = false;
  cmd.pipeline.depth_stencil.depth_write = false;
  cmd.count = 3;
  cmd.bindings = b;
  cmd.label = label;
  dev.draw(cmd);
}

}  // namespace tessera
