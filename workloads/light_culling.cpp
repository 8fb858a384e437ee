#include "light_culling.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "sim/common.h"
#include "sim/texture.h"

namespace tessera {

namespace {

// Culling widens every bound a little (depth ranges and sphere radii by a relative margin, radii also by
// an absolute one at the scale of the coordinates), so that rounding in the fragment's own position can
// never put a contributing light outside its list. Costs a few false positives, never a light.
constexpr double kRel = 1.0 / 1024.0;
constexpr double kAbs = 1e-5;
constexpr float kInf = std::numeric_limits<float>::infinity();

float round_down(double v) {
  float f = float(v);
  return double(f) > v ? std::nextafter(f, -kInf) : f;
}
float round_up(double v) {
  float f = float(v);
  return double(f) < v ? std::nextafter(f, kInf) : f;
}

const LightGridParams& params(const ShaderResources& res) { return res.u<LightGridParams>(); }

// The group's read of every light's 16-B sphere: one vector read of the array (the invocations split it).
void report_spheres(const ComputeContext& ctx, uint32_t light_count) {
  TexelSink* sink = buffer_sink(ctx.sampling);
  if (!sink || light_count == 0) return;
  const uint64_t at = ctx.res->buffers[kBufLightSpheres]->base_address;
  sink->on_buffer_reads(&at, 1, 16 * light_count);
}

// View distance of a window depth (perspective projection, depth range [0, 1]).
double view_distance(const glm::dmat4& P, double z) { return P[3][2] / (P[2][2] + z); }

// ---- light_bounds: view-space bounding sphere per light ----
class LightBoundsCS final : public ComputeShader {
 public:
  const char* name() const override { return "light_culling.bounds"; }
  glm::uvec3 local_size() const override { return {64, 1, 1}; }
  ShaderCost cost() const override { return {40, 0, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const LightGridParams& p = params(*ctx.res);
    const GpuLight* lights = reinterpret_cast<const GpuLight*>(ctx.res->buffers[kBufLights]->bytes.data());
    float* out = reinterpret_cast<float*>(ctx.rw_buffers[kBufLightSpheres]->bytes.data());
    const glm::dmat4 V(p.view);
    const double eye_len = glm::length(glm::dvec3(glm::inverse(V)[3]));
    const uint32_t first = ctx.group_id.x * 64, last = std::min(p.light_count, first + 64);
    for (uint32_t i = first; i < last; ++i) {
      const GpuLight& l = lights[i];
      const glm::dvec3 pos(l.position_range);
      const double range = l.position_range.w;
      glm::dvec3 centre = pos;
      double radius = range;
      if (range <= 0.0 || int(l.color_type.a) == int(LightType::Directional)) {
        radius = std::numeric_limits<double>::infinity();
      } else if (int(l.color_type.a) == int(LightType::Spot) && l.cone.x > 0.0f) {
        // The spherical sector of the cone (outer angle, widened by 1 mrad) inside the range sphere.
        const double cos_outer = std::clamp(-double(l.cone.y) / double(l.cone.x), -1.0, 1.0);
        const double theta = std::acos(cos_outer) + 1e-3;
        const glm::dvec3 dir = glm::normalize(glm::dvec3(l.direction));
        if (theta < glm::radians(89.0)) {
          double r, along;
          if (theta <= glm::pi<double>() / 4) {
            r = range / (2.0 * std::cos(theta));  // sphere through the apex and the rim
            along = r;
          } else {
            r = range * std::sin(theta);          // sphere on the rim circle
            along = range * std::cos(theta);
          }
          if (r < radius) {
            radius = r;
            centre = pos + dir * along;
          }
        }
      }
      const glm::dvec3 c = glm::dvec3(V * glm::dvec4(centre, 1.0));
      if (std::isfinite(radius)) radius = radius * (1.0 + kRel) + kAbs * (glm::length(pos) + eye_len + range);
      out[4 * i + 0] = float(c.x);
      out[4 * i + 1] = float(c.y);
      out[4 * i + 2] = float(c.z);
      out[4 * i + 3] = std::isfinite(radius) ? round_up(radius) : kInf;
    }
    ctx.counters->buffer_bytes_read += uint64_t(last - first) * sizeof(GpuLight);
    if (TexelSink* sink = buffer_sink(ctx.sampling); sink && last > first) {
      // Each invocation's GpuLight record (the detailed models' per-access buffer reads).
      uint64_t at[64];
      for (uint32_t i = first; i < last; ++i) at[i - first] = ctx.res->buffers[kBufLights]->base_address + uint64_t(i) * sizeof(GpuLight);
      sink->on_buffer_reads(at, last - first, uint32_t(sizeof(GpuLight)));
    }
    ctx.counters->buffer_bytes_written += uint64_t(last - first) * 16;
  }
};

struct Plane {
  glm::dvec3 n;
  double d;
};
// Plane a x_clip + b y_clip + c w_clip >= 0 in view space, normalised.
Plane clip_plane(const glm::dmat4& P, double ax, double ay, double aw) {
  glm::dvec4 r(0.0);
  for (int col = 0; col < 4; ++col) r[col] = ax * P[col][0] + ay * P[col][1] + aw * P[col][3];
  const double len = glm::length(glm::dvec3(r));
  return {glm::dvec3(r) / len, r.w / len};
}

// Writes a list into its slot (or marks it overflowed) and returns the bytes written for its entries.
uint64_t write_list(const uint32_t* found, uint32_t count, uint32_t cap, uint32_t slot, uint32_t* lists,
                    uint32_t& offset, uint32_t& out_count, uint32_t light_count) {
  if (count > cap) {
    offset = kListAllLights;
    out_count = light_count;
    return 0;
  }
  offset = slot;
  out_count = count;
  std::memcpy(lists + slot, found, size_t(count) * 4);
  return uint64_t(count) * 4;
}

// ---- light_culling: one workgroup per screen tile ----
class TileCullingCS final : public ComputeShader {
 public:
  const char* name() const override { return "forward_plus.light_culling"; }
  glm::uvec3 local_size() const override { return {16, 16, 1}; }
  ShaderCost cost() const override { return {30, 0, 0, 12}; }
  void run_group(ComputeContext& ctx) const override {
    const LightGridParams& p = params(*ctx.res);
    const Texture& depth = *ctx.res->textures[0];
    const float* spheres = reinterpret_cast<const float*>(ctx.res->buffers[kBufLightSpheres]->bytes.data());
    TileHeader* headers = reinterpret_cast<TileHeader*>(ctx.rw_buffers[kBufLightGrid]->bytes.data());
    uint32_t* lists = reinterpret_cast<uint32_t*>(ctx.rw_buffers[kBufLightIndices]->bytes.data());
    const uint32_t tx = ctx.group_id.x, ty = ctx.group_id.y, tile = ty * p.tiles_x + tx;
    const uint32_t x0 = tx * p.tile_px, y0 = ty * p.tile_px;
    const uint32_t x1 = std::min(p.width, x0 + p.tile_px), y1 = std::min(p.height, y0 + p.tile_px);

    // Depth bounds over every sample of the tile: opaque over the written ones, blended up to the farthest.
    // Reversed-Z stores 1 at the near plane and clears to 0: the same bounds with the order flipped.
    float zmin = kInf, zmax = -kInf, zmax_all = 0.0f, zmin_all = 1.0f;
    const uint32_t samples = depth.samples();
    const bool reversed = p.reversed_z != 0;
    for (uint32_t y = y0; y < y1; ++y) {
      for (uint32_t x = x0; x < x1; ++x)
        for (uint32_t s = 0; s < samples; ++s) {
          const float z = depth.load_depth(x, y, s);
          zmax_all = std::max(zmax_all, z);
          zmin_all = std::min(zmin_all, z);
          if (reversed ? z > 0.0f : z < 1.0f) {
            zmin = std::min(zmin, z);
            zmax = std::max(zmax, z);
          }
        }
      // A row's samples are consecutive in memory: one batch of addresses for the texture cache models.
      report_texel_run(depth, depth.offset(0, 0, x0, y, 0), (x1 - x0) * samples, *ctx.sampling);
    }
    const glm::dmat4 P(p.proj);
    const bool any_opaque = zmin <= zmax;
    const float near_z = reversed ? zmax : zmin, far_z = reversed ? zmin : zmax;
    const double lo_o = any_opaque ? view_distance(P, near_z) * (1.0 - kRel) : 0.0;
    const double hi_o = any_opaque ? view_distance(P, far_z) * (1.0 + kRel) : 0.0;
    const double hi_b = view_distance(P, reversed ? zmin_all : zmax_all) * (1.0 + kRel);

    // Side planes through the eye and the tile's pixel edges.
    const double xl = 2.0 * x0 / p.width - 1.0, xr = 2.0 * x1 / p.width - 1.0;
    const double yt = 1.0 - 2.0 * y0 / p.height, yb = 1.0 - 2.0 * y1 / p.height;
    const Plane planes[4] = {clip_plane(P, 1, 0, -xl), clip_plane(P, -1, 0, xr), clip_plane(P, 0, 1, -yb),
                             clip_plane(P, 0, -1, yt)};

    std::vector<uint32_t> opaque, blended;
    opaque.reserve(p.light_count);
    blended.reserve(p.light_count);
    for (uint32_t i = 0; i < p.light_count; ++i) {
      const glm::dvec3 c(spheres[4 * i], spheres[4 * i + 1], spheres[4 * i + 2]);
      const double r = spheres[4 * i + 3];
      if (std::isinf(r)) {
        opaque.push_back(i);
        blended.push_back(i);
        continue;
      }
      bool inside = true;
      for (const Plane& pl : planes) inside = inside && glm::dot(pl.n, c) + pl.d >= -r;
      if (!inside) continue;
      const double dc = -c.z;
      if (any_opaque && dc + r >= lo_o && dc - r <= hi_o) opaque.push_back(i);
      if (dc + r >= 0.0 && dc - r <= hi_b) blended.push_back(i);
    }
    ctx.counters->buffer_bytes_read += uint64_t(p.light_count) * 16;
    report_spheres(ctx, p.light_count);

    TileHeader h{};
    const uint32_t base = tile * 2 * p.capacity;
    uint64_t written = sizeof(TileHeader);
    written += write_list(opaque.data(), uint32_t(opaque.size()), p.capacity, base, lists, h.opaque_offset,
                          h.opaque_count, p.light_count);
    written += write_list(blended.data(), uint32_t(blended.size()), p.capacity, base + p.capacity, lists,
                          h.blended_offset, h.blended_count, p.light_count);
    h.opaque_lo = any_opaque ? round_down(lo_o) : kInf;
    h.opaque_hi = any_opaque ? round_up(hi_o) : -kInf;
    h.blended_hi = round_up(hi_b);
    headers[tile] = h;
    ctx.counters->buffer_bytes_written += written;
  }
};

// ---- light_assignment: one workgroup per cluster ----
class ClusterAssignmentCS final : public ComputeShader {
 public:
  const char* name() const override { return "clustered.light_assignment"; }
  glm::uvec3 local_size() const override { return {64, 1, 1}; }
  ShaderCost cost() const override { return {40, 0, 0, 10}; }
  void run_group(ComputeContext& ctx) const override {
    const LightGridParams& p = params(*ctx.res);
    const float* spheres = reinterpret_cast<const float*>(ctx.res->buffers[kBufLightSpheres]->bytes.data());
    ClusterHeader* headers = reinterpret_cast<ClusterHeader*>(ctx.rw_buffers[kBufLightGrid]->bytes.data());
    uint32_t* lists = reinterpret_cast<uint32_t*>(ctx.rw_buffers[kBufLightIndices]->bytes.data());
    const glm::uvec3 g = ctx.group_id;
    const uint32_t cluster = (g.z * p.clusters_y + g.y) * p.clusters_x + g.x;
    const double x0 = cluster_first_px(g.x, p.clusters_x, p.width), x1 = cluster_first_px(g.x + 1, p.clusters_x, p.width);
    const double y0 = cluster_first_px(g.y, p.clusters_y, p.height), y1 = cluster_first_px(g.y + 1, p.clusters_y, p.height);
    float lo, hi;
    cluster_slice_range(p, g.z, lo, hi);

    // View-space box around the cluster: the corner rays at the slice's near and far distances.
    const glm::dmat4 inv_p = glm::inverse(glm::dmat4(p.proj));
    glm::dvec3 bmin(std::numeric_limits<double>::infinity()), bmax(-std::numeric_limits<double>::infinity());
    for (int corner = 0; corner < 4; ++corner) {
      const double px = (corner & 1) ? x1 : x0, py = (corner & 2) ? y1 : y0;
      const glm::dvec4 v = inv_p * glm::dvec4(2.0 * px / p.width - 1.0, 1.0 - 2.0 * py / p.height, 0.5, 1.0);
      const glm::dvec3 dir = glm::dvec3(v) / -v.z;  // at view distance 1
      for (double d : {double(lo), double(hi)}) {
        bmin = glm::min(bmin, dir * d);
        bmax = glm::max(bmax, dir * d);
      }
    }
    const glm::dvec3 pad = (glm::abs(bmin) + glm::abs(bmax)) * 1e-6;
    bmin -= pad;
    bmax += pad;

    std::vector<uint32_t> found;
    found.reserve(p.light_count);
    for (uint32_t i = 0; i < p.light_count; ++i) {
      const double r = spheres[4 * i + 3];
      if (!std::isinf(r)) {
        const glm::dvec3 c(spheres[4 * i], spheres[4 * i + 1], spheres[4 * i + 2]);
        const glm::dvec3 q = c - glm::clamp(c, bmin, bmax);
        if (glm::dot(q, q) > r * r) continue;
      }
      found.push_back(i);
    }
    ctx.counters->buffer_bytes_read += uint64_t(p.light_count) * 16;
    report_spheres(ctx, p.light_count);
    ClusterHeader h{};
    const uint64_t written = sizeof(ClusterHeader) + write_list(found.data(), uint32_t(found.size()), p.capacity,
                                                                cluster * p.capacity, lists, h.offset, h.count,
                                                                p.light_count);
    headers[cluster] = h;
    ctx.counters->buffer_bytes_written += written;
  }
};

const LightBoundsCS kBounds;
const TileCullingCS kTiles;
const ClusterAssignmentCS kClusters;
const bool registered = (register_shader(&kBounds), register_shader(&kTiles), register_shader(&kClusters), true);

LightListRef resolve(const LightGridParams& p, const ShaderResources& res, uint32_t offset, uint32_t count) {
  if (offset == kListAllLights) return {nullptr, p.light_count};
  const Buffer* b = res.buffers[kBufLightIndices];
  return {reinterpret_cast<const uint32_t*>(b->bytes.data()) + offset, count, b->base_address + 4ull * offset};
}

float view_depth(const LightGridParams& p, const glm::vec3& pos) { return -(p.view * glm::vec4(pos, 1.0f)).z; }

}  // namespace

void set_cluster_slices(LightGridParams& p, float near_split) {
  const uint32_t Z = p.clusters_z;
  TESSERA_CHECK(Z >= 1 && Z <= kMaxClusterSlices, "cluster slice count out of range");
  for (float& b : p.slice_bound) b = 0.0f;
  if (Z == 1) {
    p.slice_bound[1] = p.zfar;
    return;
  }
  const double split = std::clamp(double(near_split), double(p.znear), double(p.zfar));
  p.slice_bound[1] = float(split);
  for (uint32_t k = 2; k < Z; ++k) p.slice_bound[k] = float(split * std::pow(p.zfar / split, double(k - 1) / (Z - 1)));
  p.slice_bound[Z] = p.zfar;
}

uint32_t cluster_slice(const LightGridParams& p, float d) {
  const uint32_t Z = p.clusters_z;
  const float split = p.slice_bound[1];
  if (Z == 1 || !(d >= split)) return 0;
  const float k = 1.0f + std::floor(std::log(d / split) * float(Z - 1) / std::log(p.zfar / split));
  return k >= float(Z - 1) ? Z - 1 : uint32_t(std::max(k, 1.0f));
}

void cluster_slice_range(const LightGridParams& p, uint32_t k, float& lo, float& hi) {
  lo = round_down(double(p.slice_bound[k]) * (1.0 - kRel));
  hi = round_up(double(p.slice_bound[k + 1]) * (1.0 + kRel));
}

LightListRef tile_light_list(const ShaderResources& res, const LightGridParams& p, int x, int y, const glm::vec3& pos,
                             Counters& c, TexelSink* sink) {
  const uint32_t tile = (uint32_t(y) / p.tile_px) * p.tiles_x + uint32_t(x) / p.tile_px;
  const TileHeader& h = reinterpret_cast<const TileHeader*>(res.buffers[kBufLightGrid]->bytes.data())[tile];
  c.buffer_bytes_read += sizeof(TileHeader);
  if (sink) {
    const uint64_t at = res.buffers[kBufLightGrid]->base_address + uint64_t(tile) * sizeof(TileHeader);
    sink->on_buffer_reads(&at, 1, sizeof(TileHeader));
  }
  const float d = view_depth(p, pos);
  if (!p.blended && d >= h.opaque_lo && d <= h.opaque_hi) return resolve(p, res, h.opaque_offset, h.opaque_count);
  if (d >= 0.0f && d <= h.blended_hi) return resolve(p, res, h.blended_offset, h.blended_count);
  return {nullptr, p.light_count};
}

LightListRef cluster_light_list(const ShaderResources& res, const LightGridParams& p, int x, int y,
                                const glm::vec3& pos, Counters& c, TexelSink* sink) {
  const float d = view_depth(p, pos);
  uint32_t k = cluster_slice(p, d);
  float lo, hi;
  cluster_slice_range(p, k, lo, hi);
  if (d < lo && k > 0) cluster_slice_range(p, --k, lo, hi);
  else if (d > hi && k + 1 < p.clusters_z) cluster_slice_range(p, ++k, lo, hi);
  if (!(d >= lo && d <= hi)) return {nullptr, p.light_count};
  const uint32_t cx = uint32_t(uint64_t(x) * p.clusters_x / p.width), cy = uint32_t(uint64_t(y) * p.clusters_y / p.height);
  const uint32_t cluster = (k * p.clusters_y + cy) * p.clusters_x + cx;
  const ClusterHeader& h = reinterpret_cast<const ClusterHeader*>(res.buffers[kBufLightGrid]->bytes.data())[cluster];
  c.buffer_bytes_read += sizeof(ClusterHeader);
  if (sink) {
    const uint64_t at = res.buffers[kBufLightGrid]->base_address + uint64_t(cluster) * sizeof(ClusterHeader);
    sink->on_buffer_reads(&at, 1, sizeof(ClusterHeader));
  }
  return resolve(p, res, h.offset, h.count);
}

const ComputeShader* light_bounds_cs() { return &kBounds; }
const ComputeShader* tile_culling_cs() { return &kTiles; }
const ComputeShader* cluster_assignment_cs() { return &kClusters; }

}  // namespace tessera
