// Ray-traced AO on Embree 3: one world-space triangle geometry per draw, an alpha-mask filter for MASK
// materials, and a deterministic per-pixel sample sequence traced in packets over TBB pixel blocks.
#include "rtao.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <string>

#include "sim/common.h"

namespace tessera {

namespace {

const char* error_name(RTCError e) {
  switch (e) {
    case RTC_ERROR_NONE: return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN: return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT: return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION: return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY: return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU: return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED: return "RTC_ERROR_CANCELLED";
  }
  return "unknown RTCError";
}

// Out of memory and an unsupported CPU are limits of the machine for this input; anything else means
// Tessera handed Embree something wrong.
[[noreturn]] void throw_embree(RTCError e, const std::string& call, const std::string& message) {
  std::string what = std::string("Embree ") + call + " failed with " + error_name(e);
  if (!message.empty()) what += ": " + message;
  if (e == RTC_ERROR_OUT_OF_MEMORY || e == RTC_ERROR_UNSUPPORTED_CPU)
    throw InputError("ray-traced AO: " + what + " (the scene cannot be ray traced on this machine)");
  throw InternalError("ray-traced AO: " + what);
}

bool finite(glm::vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

}  // namespace

uint32_t wrap_texel(float coord, uint32_t size, Wrap wrap) {
  if (!std::isfinite(coord)) return 0;
  const int64_t n = int64_t(size);
  // Clamped far beyond any texture so the integer conversion is defined; the wrap result is unchanged
  // for repeat and mirror because the clamp bound is a multiple of every 2n up to 2^20.
  const double x = std::clamp(std::floor(double(coord) * double(size)), -double(int64_t(1) << 52),
                              double(int64_t(1) << 52));
  const int64_t i = int64_t(x);
  switch (wrap) {
    case Wrap::ClampToEdge: return uint32_t(std::clamp<int64_t>(i, 0, n - 1));
    case Wrap::MirroredRepeat: {
      const int64_t t = ((i % (2 * n)) + 2 * n) % (2 * n);
      return uint32_t(t < n ? t : 2 * n - 1 - t);
    }
    case Wrap::Repeat: break;
  }
  return uint32_t(((i % n) + n) % n);
}

namespace {

// What the alpha-mask filter needs of one MASK draw, copied so the BVH outlives the Scene.
struct AlphaMask {
  std::vector<uint32_t> indices;    // 3 per triangle
  std::vector<glm::vec2> uv;        // per vertex; empty = (0, 0)
  std::vector<float> vertex_alpha;  // COLOR_0 alpha per vertex; empty = 1
  const std::vector<uint8_t>* texture_alpha = nullptr;  // LOD 0 alpha plane, row 0 at the top; null = none
  uint32_t width = 0, height = 0;
  Wrap wrap_u = Wrap::Repeat, wrap_v = Wrap::Repeat;
  float factor_alpha = 1.0f, cutoff = 0.5f;

  // glTF MASK: opaque where alpha >= alphaCutoff. Embree's barycentrics: P = (1-u-v) v0 + u v1 + v v2.
  bool opaque_at(uint32_t triangle, float u, float v) const {
    const uint32_t i0 = indices[3 * size_t(triangle)], i1 = indices[3 * size_t(triangle) + 1],
                   i2 = indices[3 * size_t(triangle) + 2];
    const float w = 1.0f - u - v;
    float alpha = factor_alpha;
    if (!vertex_alpha.empty()) alpha *= w * vertex_alpha[i0] + u * vertex_alpha[i1] + v * vertex_alpha[i2];
    if (texture_alpha) {
      glm::vec2 st(0.0f);
      if (!uv.empty()) st = w * uv[i0] + u * uv[i1] + v * uv[i2];
      // glTF uv (0,0) is the top-left of the image and row 0 is the top: no flip.
      const uint32_t x = wrap_texel(st.x, width, wrap_u), y = wrap_texel(st.y, height, wrap_v);
      alpha *= float((*texture_alpha)[size_t(y) * width + x]) * (1.0f / 255.0f);
    }
    return alpha >= cutoff;
  }
};

// One filter for intersect and occluded rays of any packet width: rejects hits on transparent texels.
void alpha_mask_filter(const RTCFilterFunctionNArguments* args) {
  const AlphaMask* m = static_cast<const AlphaMask*>(args->geometryUserPtr);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    if (!m->opaque_at(RTCHitN_primID(args->hit, args->N, i), RTCHitN_u(args->hit, args->N, i),
                      RTCHitN_v(args->hit, args->N, i)))
      args->valid[i] = 0;
  }
}

// splitmix64's finaliser: a bijective 64-bit mix, so distinct (seed, pixel) keys give unrelated rotations.
uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

uint32_t reverse_bits(uint32_t x) {
  x = (x << 16) | (x >> 16);
  x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
  x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
  x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
  return ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
}

// Sobol's second dimension (primitive polynomial x + 1, m_k = 1): direction numbers v_1 = 2^31,
// v_k = v_(k-1) ^ (v_(k-1) >> 1). With the van der Corput first dimension the pairs form a (0,2)-sequence,
// so every first 2^m samples are stratified in all 2^m elementary intervals.
uint32_t sobol_dim1(uint32_t i) {
  uint32_t x = 0;
  for (uint32_t v = 0x80000000u; i; i >>= 1, v ^= v >> 1)
    if (i & 1u) x ^= v;
  return x;
}

struct Rotation {
  uint32_t x, y;  // Cranley-Patterson shift in 32-bit fixed point (addition wraps: a toroidal shift)
};

Rotation pixel_rotation(uint32_t seed, uint64_t pixel) {
  const uint64_t h = mix64(pixel + mix64(uint64_t(seed) + 0x9e3779b97f4a7c15ull));
  return {uint32_t(h), uint32_t(h >> 32)};
}

// The rotated sample in 32-bit fixed point: (van der Corput, Sobol dimension 1) + the pixel's shift.
glm::uvec2 shifted_sample(uint32_t sample, Rotation r) {
  return glm::uvec2(reverse_bits(sample) + r.x, sobol_dim1(sample) + r.y);
}

// Shirley-Chiu concentric map of the square to the unit disk: area preserving with low distortion,
// so the stratification survives onto the disk.
glm::vec2 disk_point(glm::uvec2 fixed) {
  const float u1 = float(fixed.x >> 8) * 0x1p-24f, u2 = float(fixed.y >> 8) * 0x1p-24f;
  const float a = 2.0f * u1 - 1.0f, b = 2.0f * u2 - 1.0f;
  if (a == 0.0f && b == 0.0f) return glm::vec2(0.0f);
  constexpr float kQuarterPi = 0.78539816339744831f;
  if (std::fabs(a) > std::fabs(b)) {
    const float phi = kQuarterPi * (b / a);
    return a * glm::vec2(std::cos(phi), std::sin(phi));
  }
  const float phi = 2.0f * kQuarterPi - kQuarterPi * (a / b);
  return b * glm::vec2(std::cos(phi), std::sin(phi));
}

glm::vec2 disk_sample(uint32_t sample, Rotation r) { return disk_point(shifted_sample(sample, r)); }

// Duff et al. 2017, "Building an Orthonormal Basis, Revisited": branchless, accurate for every unit n.
struct Frame {
  glm::vec3 t, b, n;
  explicit Frame(glm::vec3 nn) : n(nn) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float c = n.x * n.y * a;
    t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x);
    b = glm::vec3(c, sign + n.y * n.y * a, -n.y);
  }
  // Malley's method: a uniform disk point lifted to the hemisphere is cosine distributed.
  glm::vec3 lift(glm::vec2 d) const {
    return d.x * t + d.y * b + std::sqrt(std::max(0.0f, 1.0f - d.x * d.x - d.y * d.y)) * n;
  }
};

}  // namespace

struct RayTracedScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  bool include_blended = false;
  float diagonal_m = 0.0f;
  size_t triangles = 0, blended_skipped = 0;
  unsigned packet = 1;  // widest native packet width of the device: 16, 8, 4 or 1
  std::vector<uint32_t> geometry_draw;    // geomID -> draw index
  std::vector<float> geometry_winding;    // geomID -> sign of det(world): glTF's front face flips with it
  std::vector<std::unique_ptr<AlphaMask>> masks;
  std::map<int, std::vector<uint8_t>> alpha_planes;  // image index -> alpha channel

  std::mutex error_mutex;
  std::string first_error;  // from the device's error callback, any thread
  RTCError first_code = RTC_ERROR_NONE;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  static void on_error(void* user, RTCError code, const char* str) {
    Impl* self = static_cast<Impl*>(user);
    std::lock_guard<std::mutex> lock(self->error_mutex);
    if (self->first_code == RTC_ERROR_NONE) {
      self->first_code = code;
      self->first_error = str ? str : "";
    }
  }

  // Throws when the calling thread's Embree error or any error reported by the callback is pending.
  void check(const char* call) {
    const RTCError e = rtcGetDeviceError(device);
    std::lock_guard<std::mutex> lock(error_mutex);
    if (e == RTC_ERROR_NONE && first_code == RTC_ERROR_NONE) return;
    throw_embree(first_code != RTC_ERROR_NONE ? first_code : e, call, first_error);
  }

  const std::vector<uint8_t>* alpha_plane(const Scene& s, int image) {
    auto it = alpha_planes.find(image);
    if (it != alpha_planes.end()) return &it->second;
    const Image& im = s.images[size_t(image)];
    TESSERA_CHECK(im.width > 0 && im.height > 0 && im.rgba8.size() == size_t(im.width) * im.height * 4,
                  "base-colour image has width x height RGBA8 texels");
    std::vector<uint8_t> a(size_t(im.width) * im.height);
    for (size_t i = 0; i < a.size(); ++i) a[i] = im.rgba8[4 * i + 3];
    return &alpha_planes.emplace(image, std::move(a)).first->second;
  }
};

RayTracedScene::RayTracedScene(const Scene& s, const SceneInstant& instant, const RtaoOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.include_blended = options.include_blended;
  m.device = rtcNewDevice(nullptr);
  if (!m.device) throw_embree(rtcGetDeviceError(nullptr), "rtcNewDevice", "");
  rtcSetDeviceErrorFunction(m.device, &Impl::on_error, &m);
  if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_BACKFACE_CULLING_ENABLED))
    throw InternalError("ray-traced AO: this Embree is built with back-face culling; AO rays must hit both faces");
  const bool filters = rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_FILTER_FUNCTION_SUPPORTED) != 0;
  if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED)) m.packet = 16;
  else if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED)) m.packet = 8;
  else if (rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED)) m.packet = 4;

  m.scene = rtcNewScene(m.device);
  m.check("rtcNewScene");
  // Millions of rays per frame amortise the slower spatial-split build many times over.
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_HIGH);

  glm::vec3 lo(std::numeric_limits<float>::max()), hi(std::numeric_limits<float>::lowest());
  for (size_t di = 0; di < instant.draws.size(); ++di) {
    const DrawItem& d = instant.draws[di];
    TESSERA_CHECK(d.mesh >= 0 && size_t(d.mesh) < s.meshes.size(), "draw's mesh in range");
    const Mesh& mesh = s.meshes[size_t(d.mesh)];
    TESSERA_CHECK(d.primitive >= 0 && size_t(d.primitive) < mesh.primitives.size(), "draw's primitive in range");
    const Primitive& p = mesh.primitives[size_t(d.primitive)];
    TESSERA_CHECK(p.material < int(s.materials.size()), "primitive's material in range");
    static const Material kDefault;
    const Material& mat = p.material >= 0 ? s.materials[size_t(p.material)] : kDefault;
    if (mat.alpha_mode == AlphaMode::Blend && !options.include_blended) {
      ++m.blended_skipped;
      continue;
    }
    const size_t tris = p.index_count() / 3, verts = p.positions.size();
    if (tris == 0 || verts == 0) continue;

    std::vector<uint32_t> indices(3 * tris);
    for (size_t i = 0; i < indices.size(); ++i) indices[i] = p.indices.empty() ? uint32_t(i) : p.indices[i];
    for (uint32_t i : indices) TESSERA_CHECK(i < verts, "primitive's indices in range");

    // Released on every path out (the scene holds its own reference once attached).
    struct Owned {
      RTCGeometry g;
      ~Owned() {
        if (g) rtcReleaseGeometry(g);
      }
    } owned{rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE)};
    m.check("rtcNewGeometry");
    RTCGeometry g = owned.g;
    // Embree's own buffers carry the padding its SIMD loads need past the last vertex.
    auto* vb = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), verts));
    auto* ib = static_cast<uint32_t*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), tris));
    if (!vb || !ib) {
      m.check("rtcSetNewGeometryBuffer");
      throw InternalError("ray-traced AO: rtcSetNewGeometryBuffer returned no buffer");
    }
    for (size_t v = 0; v < verts; ++v) {
      const glm::vec3 w = glm::vec3(d.world * glm::vec4(p.positions[v], 1.0f));
      vb[3 * v] = w.x, vb[3 * v + 1] = w.y, vb[3 * v + 2] = w.z;
    }
    std::copy(indices.begin(), indices.end(), ib);

    if (mat.alpha_mode == AlphaMode::Mask) {
      if (!filters)
        throw InternalError(
            "ray-traced AO: this Embree is built without filter functions, needed for alpha-MASK materials");
      auto mask = std::make_unique<AlphaMask>();
      mask->indices = std::move(indices);
      mask->factor_alpha = mat.base_color_factor.a;
      mask->cutoff = mat.alpha_cutoff;
      if (!p.colors.empty()) {
        TESSERA_CHECK(p.colors.size() == verts, "COLOR_0 per vertex");
        mask->vertex_alpha.resize(verts);
        for (size_t v = 0; v < verts; ++v) mask->vertex_alpha[v] = p.colors[v].a;
      }
      const TextureRef& tex = mat.base_color;
      if (tex.image >= 0) {
        TESSERA_CHECK(size_t(tex.image) < s.images.size(), "base-colour image in range");
        mask->texture_alpha = m.alpha_plane(s, tex.image);
        mask->width = s.images[size_t(tex.image)].width;
        mask->height = s.images[size_t(tex.image)].height;
        mask->wrap_u = tex.sampler.wrap_u;
        mask->wrap_v = tex.sampler.wrap_v;
        // As the rasterizer's shaders: TEXCOORD_1 when asked for, TEXCOORD_0 otherwise.
        const std::vector<glm::vec2>& uv = tex.texcoord == 1 ? p.uv1 : p.uv0;
        if (!uv.empty()) {
          TESSERA_CHECK(uv.size() == verts, "TEXCOORD per vertex");
          mask->uv = uv;
        }
      }
      rtcSetGeometryUserData(g, mask.get());
      rtcSetGeometryIntersectFilterFunction(g, &alpha_mask_filter);
      rtcSetGeometryOccludedFilterFunction(g, &alpha_mask_filter);
      m.masks.push_back(std::move(mask));
    }
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(m.scene, g);
    m.check("rtcAttachGeometry");
    TESSERA_CHECK(id == m.geometry_draw.size(), "Embree geometry ids are dense from 0");
    m.geometry_draw.push_back(uint32_t(di));
    m.geometry_winding.push_back(glm::determinant(glm::mat3(d.world)) < 0.0f ? -1.0f : 1.0f);
    m.triangles += tris;
    lo = glm::min(lo, d.world_min);
    hi = glm::max(hi, d.world_max);
  }
  rtcCommitScene(m.scene);
  m.check("rtcCommitScene");
  m.diagonal_m = m.geometry_draw.empty() ? 0.0f : glm::length(hi - lo);
}

RayTracedScene::~RayTracedScene() = default;

bool RayTracedScene::include_blended() const { return impl_->include_blended; }
float RayTracedScene::scene_diagonal_m() const { return impl_->diagonal_m; }
size_t RayTracedScene::triangle_count() const { return impl_->triangles; }
size_t RayTracedScene::geometry_count() const { return impl_->geometry_draw.size(); }
size_t RayTracedScene::masked_geometry_count() const { return impl_->masks.size(); }
size_t RayTracedScene::blended_draws_skipped() const { return impl_->blended_skipped; }

float RayTracedScene::origin_offset_m(glm::vec3 p, const RtaoOptions& options) const {
  if (options.origin_offset_m >= 0.0f) return options.origin_offset_m;
  const float extent = std::max({impl_->diagonal_m, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
  return 1e-5f * extent;
}

namespace {

RTCRay make_ray(glm::vec3 o, glm::vec3 d, float tfar) {
  RTCRay r;
  r.org_x = o.x, r.org_y = o.y, r.org_z = o.z;
  r.dir_x = d.x, r.dir_y = d.y, r.dir_z = d.z;
  r.tnear = 0.0f;
  r.tfar = tfar;
  r.time = 0.0f;
  r.mask = 0xffffffffu;
  r.id = 0;
  r.flags = 0;
  return r;
}

}  // namespace

bool RayTracedScene::occluded(glm::vec3 origin, glm::vec3 dir, float tfar_m) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r = make_ray(origin, dir, tfar_m);
  rtcOccluded1(impl_->scene, &ctx, &r);
  return r.tfar < 0.0f;  // Embree sets tfar to -inf on a hit
}

bool RayTracedScene::intersect(glm::vec3 origin, glm::vec3 dir, float tfar_m, RtHit& hit) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  RTCRayHit rh;
  rh.ray = make_ray(origin, dir, tfar_m);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  for (unsigned& id : rh.hit.instID) id = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit.t_m = rh.ray.tfar;
  hit.position = origin + rh.ray.tfar * dir;
  hit.draw = impl_->geometry_draw[rh.hit.geomID];
  hit.triangle = rh.hit.primID;
  // The glTF front face (counter-clockwise, flipped by a mirroring world matrix), from the vertices.
  RTCGeometry g = rtcGetGeometry(impl_->scene, rh.hit.geomID);
  const auto* vb = static_cast<const float*>(rtcGetGeometryBufferData(g, RTC_BUFFER_TYPE_VERTEX, 0));
  const auto* ib = static_cast<const uint32_t*>(rtcGetGeometryBufferData(g, RTC_BUFFER_TYPE_INDEX, 0));
  glm::vec3 v[3];
  for (int k = 0; k < 3; ++k) {
    const uint32_t i = ib[3 * size_t(rh.hit.primID) + k];
    v[k] = glm::vec3(vb[3 * size_t(i)], vb[3 * size_t(i) + 1], vb[3 * size_t(i) + 2]);
  }
  const glm::vec3 n = glm::cross(v[1] - v[0], v[2] - v[0]) * impl_->geometry_winding[rh.hit.geomID];
  const float len = glm::length(n);
  hit.geometric_normal = len > 0.0f ? n / len : glm::vec3(0.0f);
  return true;
}

glm::vec3 rtao_direction(glm::vec3 n, uint32_t seed, uint64_t pixel, uint32_t sample) {
  return Frame(n).lift(disk_sample(sample, pixel_rotation(seed, pixel)));
}

namespace {

// Rays of one pixel in packets of W (Embree's native width), returns the rays that hit nothing.
template <unsigned W, typename Packet>
uint32_t unoccluded_rays(RTCScene scene, RTCIntersectContext& ctx, const Frame& f, glm::vec3 origin,
                         float tfar, uint32_t spp, Rotation rot,
                         void (*trace)(const int*, RTCScene, RTCIntersectContext*, Packet*)) {
  // Packets of similar directions traverse the BVH together (about 20% faster on DamagedHelmet): each
  // chunk of samples is counting-sorted by the samples' 4x4 cell of the unit square, which the concentric
  // map keeps compact on the disk. The count of clear rays does not depend on the order, nor the result.
  constexpr uint32_t kChunk = 1024;
  glm::uvec2 fixed[kChunk];
  uint32_t order[kChunk];
  auto cell = [](glm::uvec2 p) { return (p.x >> 30) << 2 | p.y >> 30; };
  alignas(64) int valid[W];
  alignas(64) Packet rays;
  uint32_t clear = 0;
  for (uint64_t c0 = 0; c0 < spp; c0 += kChunk) {
    const uint32_t n = uint32_t(std::min<uint64_t>(kChunk, spp - c0));
    uint32_t start[17] = {};
    for (uint32_t j = 0; j < n; ++j) {
      fixed[j] = shifted_sample(uint32_t(c0 + j), rot);
      ++start[cell(fixed[j]) + 1];
    }
    for (int c = 0; c < 16; ++c) start[c + 1] += start[c];
    for (uint32_t j = 0; j < n; ++j) order[start[cell(fixed[j])]++] = j;

    for (uint32_t j0 = 0; j0 < n; j0 += W) {
      for (unsigned k = 0; k < W; ++k) {
        const bool live = j0 + k < n;
        const uint32_t j = live ? order[j0 + k] : order[j0];
        valid[k] = live ? -1 : 0;
        const glm::vec3 d = f.lift(disk_point(fixed[j]));
        rays.org_x[k] = origin.x, rays.org_y[k] = origin.y, rays.org_z[k] = origin.z;
        rays.dir_x[k] = d.x, rays.dir_y[k] = d.y, rays.dir_z[k] = d.z;
        rays.tnear[k] = 0.0f;
        rays.tfar[k] = tfar;
        rays.time[k] = 0.0f;
        rays.mask[k] = 0xffffffffu;
        rays.id[k] = uint32_t(c0 + j);
        rays.flags[k] = 0;
      }
      trace(valid, scene, &ctx, &rays);
      for (unsigned k = 0; k < W; ++k) clear += (valid[k] != 0 && rays.tfar[k] >= 0.0f) ? 1u : 0u;
    }
  }
  return clear;
}

uint32_t unoccluded_rays_1(RTCScene scene, RTCIntersectContext& ctx, const Frame& f, glm::vec3 origin,
                           float tfar, uint32_t spp, Rotation rot) {
  uint32_t clear = 0;
  for (uint64_t s = 0; s < spp; ++s) {
    RTCRay r = make_ray(origin, f.lift(disk_sample(uint32_t(s), rot)), tfar);
    rtcOccluded1(scene, &ctx, &r);
    clear += r.tfar >= 0.0f ? 1u : 0u;
  }
  return clear;
}

}  // namespace

std::vector<float> ray_traced_ao(const RayTracedScene& rts, const std::vector<glm::vec3>& positions_world,
                                 const std::vector<glm::vec3>& normals_world, const std::vector<uint8_t>& mask,
                                 const RtaoOptions& options, RtaoStats* stats, const std::vector<float>* min_offsets_m) {
  const size_t n = positions_world.size();
  if (min_offsets_m && min_offsets_m->size() != n)
    throw InternalError("ray_traced_ao: " + std::to_string(min_offsets_m->size()) + " minimum offsets for " +
                        std::to_string(n) + " pixels");
  if (normals_world.size() != n || mask.size() != n)
    throw InternalError("ray_traced_ao: positions (" + std::to_string(n) + "), normals (" +
                        std::to_string(normals_world.size()) + ") and mask (" + std::to_string(mask.size()) +
                        ") differ in size");
  if (options.include_blended != rts.include_blended())
    throw InternalError("ray_traced_ao: options.include_blended differs from the RayTracedScene's build");
  if (!(options.radius_m > 0.0f) || !std::isfinite(options.radius_m))
    throw InputError("ray-traced AO: radius must be positive and finite, got " + std::to_string(options.radius_m));
  if (options.spp == 0) throw InputError("ray-traced AO: spp must be at least 1");
  if (!std::isfinite(options.origin_offset_m))
    throw InputError("ray-traced AO: origin offset must be finite");
  if (options.packet_width != 0 && options.packet_width != 1 && options.packet_width != 4 &&
      options.packet_width != 8 && options.packet_width != 16)
    throw InputError("ray-traced AO: packet width must be 0, 1, 4, 8 or 16, got " +
                     std::to_string(options.packet_width));

  RayTracedScene::Impl& impl = *rts.impl_;
  const unsigned packet = options.packet_width ? options.packet_width : impl.packet;
  std::vector<float> ao(n, 1.0f);
  std::atomic<uint64_t> traced{0}, degenerate{0};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    uint64_t local_traced = 0, local_degenerate = 0;
    for (size_t i = r.begin(); i != r.end(); ++i) {
      if (!mask[i]) continue;
      const glm::vec3 p = positions_world[i], nn = normals_world[i];
      const float len2 = glm::dot(nn, nn);
      if (!finite(p) || !finite(nn) || !(len2 > 1e-30f) || !std::isfinite(len2)) {
        ++local_degenerate;
        continue;
      }
      const Frame f(nn / std::sqrt(len2));
      const float offset = std::max(rts.origin_offset_m(p, options), min_offsets_m ? (*min_offsets_m)[i] : 0.0f);
      const glm::vec3 origin = p + offset * f.n;
      if (!finite(origin)) {
        ++local_degenerate;
        continue;
      }
      const Rotation rot = pixel_rotation(options.seed, i);
      const float r_m = options.radius_m;
      const uint32_t spp = options.spp;
      uint32_t clear = 0;
      switch (packet) {
        case 16: clear = unoccluded_rays<16>(impl.scene, ctx, f, origin, r_m, spp, rot, &rtcOccluded16); break;
        case 8: clear = unoccluded_rays<8>(impl.scene, ctx, f, origin, r_m, spp, rot, &rtcOccluded8); break;
        case 4: clear = unoccluded_rays<4>(impl.scene, ctx, f, origin, r_m, spp, rot, &rtcOccluded4); break;
        default: clear = unoccluded_rays_1(impl.scene, ctx, f, origin, r_m, spp, rot); break;
      }
      ao[i] = float(double(clear) / double(options.spp));  // correctly rounded: all clear gives exactly 1
      ++local_traced;
    }
    traced += local_traced;
    degenerate += local_degenerate;
  });
  impl.check("rtcOccluded");
  if (stats) {
    stats->traced_pixels = traced;
    stats->degenerate_pixels = degenerate;
    stats->rays = traced * uint64_t(options.spp);
  }
  return ao;
}

float rtao_standard_error(float ao, uint32_t spp) {
  if (spp == 0) return 0.0f;
  const double p = std::clamp(double(ao), 0.0, 1.0);
  return float(std::sqrt(p * (1.0 - p) / double(spp)));
}

std::vector<float> rtao_standard_error(const std::vector<float>& ao, uint32_t spp) {
  std::vector<float> out(ao.size());
  for (size_t i = 0; i < ao.size(); ++i) out[i] = rtao_standard_error(ao[i], spp);
  return out;
}

}  // namespace tessera
