// The embedded default scene: a 30 x 30 m courtyard built in code, deterministic (no files, no clock,
// one fixed-seed LCG), sized so every pipeline stage has work: depth complexity from a colonnade with
// arches, a glossy normal-mapped floor, textures with mip chains, emissive objects for bloom, a
// blended glass pane, alpha-tested lattices, 256 finite-range point/spot lights plus a sun, and one
// animated object.
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtx/quaternion.hpp>
#include <numbers>

#include "sim/scene.h"

namespace tessera {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

// Fixed-seed 64-bit LCG (Knuth's MMIX constants); the top bits are the best distributed.
struct Lcg {
  uint64_t state;
  explicit Lcg(uint64_t seed) : state(seed) {}
  float next() {  // [0, 1)
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return float(state >> 40) / float(1ull << 24);
  }
  float range(float lo, float hi) { return lo + (hi - lo) * next(); }
};

struct Vertex {
  glm::vec3 pos, normal;
  glm::vec2 uv;
};

// Appends a (rows x cols)-cell grid of vertices from f(i, j), i in [0, rows], j in [0, cols]. Each
// triangle is wound CCW as seen from the side its vertex normals point to (glTF front faces), so
// winding follows the analytic normals; collapsed triangles (sphere poles) are dropped.
template <class F>
void add_grid(Primitive& p, int rows, int cols, F&& f) {
  const uint32_t base = uint32_t(p.positions.size());
  for (int i = 0; i <= rows; ++i)
    for (int j = 0; j <= cols; ++j) {
      const Vertex v = f(i, j);
      p.positions.push_back(v.pos);
      p.normals.push_back(glm::normalize(v.normal));
      p.uv0.push_back(v.uv);
    }
  auto at = [&](int i, int j) { return base + uint32_t(i * (cols + 1) + j); };
  auto tri = [&](uint32_t a, uint32_t b, uint32_t c) {
    const glm::vec3 e = glm::cross(p.positions[b] - p.positions[a], p.positions[c] - p.positions[a]);
    if (glm::length(e) < 1e-9f) return;
    const glm::vec3 n = p.normals[a] + p.normals[b] + p.normals[c];
    if (glm::dot(e, n) < 0.0f) std::swap(b, c);
    p.indices.insert(p.indices.end(), {a, b, c});
  };
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      tri(at(i, j), at(i + 1, j), at(i, j + 1));
      tri(at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
    }
}

// Flat rectangle origin + s*eu + t*ev (s, t in [0, 1]); uv = (s*su, t*sv). With ev pointing down
// a wall, images appear upright.
void add_quad(Primitive& p, glm::vec3 origin, glm::vec3 eu, glm::vec3 ev, glm::vec3 normal, float su, float sv,
              int segs_u = 1, int segs_v = 1) {
  add_grid(p, segs_v, segs_u, [&](int i, int j) {
    const float s = float(j) / float(segs_u), t = float(i) / float(segs_v);
    return Vertex{origin + s * eu + t * ev, normal, {s * su, t * sv}};
  });
}

// Axis-aligned box, uv in metres / tile_m on every face, upright on the vertical faces.
void add_box(Primitive& p, glm::vec3 lo, glm::vec3 hi, float tile_m = 1.0f) {
  const glm::vec3 d = hi - lo;
  const float k = 1.0f / tile_m;
  add_quad(p, {hi.x, hi.y, hi.z}, {0, 0, -d.z}, {0, -d.y, 0}, {1, 0, 0}, d.z * k, d.y * k);
  add_quad(p, {lo.x, hi.y, lo.z}, {0, 0, d.z}, {0, -d.y, 0}, {-1, 0, 0}, d.z * k, d.y * k);
  add_quad(p, {lo.x, hi.y, hi.z}, {d.x, 0, 0}, {0, -d.y, 0}, {0, 0, 1}, d.x * k, d.y * k);
  add_quad(p, {hi.x, hi.y, lo.z}, {-d.x, 0, 0}, {0, -d.y, 0}, {0, 0, -1}, d.x * k, d.y * k);
  add_quad(p, {lo.x, hi.y, lo.z}, {d.x, 0, 0}, {0, 0, d.z}, {0, 1, 0}, d.x * k, d.z * k);
  add_quad(p, {lo.x, lo.y, hi.z}, {d.x, 0, 0}, {0, 0, -d.z}, {0, -1, 0}, d.x * k, d.z * k);
}

// Open cylinder around +Y from y0 to y1 (caps are hidden by the plinth and capital).
void add_cylinder(Primitive& p, float radius, float y0, float y1, int segments, int rings) {
  add_grid(p, rings, segments, [&](int i, int j) {
    const float a = 2.0f * kPi * float(j) / float(segments);
    const float y = y1 + (y0 - y1) * float(i) / float(rings);
    // -sin so u runs to the viewer's right seen from outside.
    const glm::vec3 n(std::cos(a), 0.0f, -std::sin(a));
    return Vertex{glm::vec3(radius * n.x, y, radius * n.z), n, {float(j) / float(segments) * 2.0f, (y1 - y) / (y1 - y0)}};
  });
}

// Flat disc facing +Y at height y, as a polar grid.
void add_disc(Primitive& p, float radius, float y, int segments, int rings, float tile_m) {
  add_grid(p, rings, segments, [&](int i, int j) {
    const float a = 2.0f * kPi * float(j) / float(segments);
    const float r = radius * float(i) / float(rings);
    const glm::vec3 pos(r * std::cos(a), y, r * std::sin(a));
    return Vertex{pos, {0, 1, 0}, {pos.x / tile_m, pos.z / tile_m}};
  });
}

void add_sphere(Primitive& p, glm::vec3 center, float radius, int slices, int stacks) {
  add_grid(p, stacks, slices, [&](int i, int j) {
    const float theta = kPi * float(i) / float(stacks);  // from the north pole
    const float phi = 2.0f * kPi * float(j) / float(slices);
    const glm::vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta), -std::sin(theta) * std::sin(phi));
    return Vertex{center + radius * n, n, {float(j) / float(slices), float(i) / float(stacks)}};
  });
}

// Torus around `axis` (unit Y or Z), major radius R, tube radius r.
void add_torus(Primitive& p, float R, float r, int major, int minor, bool vertical) {
  add_grid(p, major, minor, [&](int i, int j) {
    const float u = 2.0f * kPi * float(i) / float(major), v = 2.0f * kPi * float(j) / float(minor);
    glm::vec3 n(std::cos(v) * std::cos(u), std::sin(v), std::cos(v) * std::sin(u));
    glm::vec3 c(R * std::cos(u), 0.0f, R * std::sin(u));
    if (vertical) {  // rotate +90 degrees about X: y -> z, z -> -y
      n = glm::vec3(n.x, -n.z, n.y);
      c = glm::vec3(c.x, -c.z, c.y);
    }
    return Vertex{c + r * n, n, {float(i) / float(major) * 4.0f, float(j) / float(minor)}};
  });
}

// (p, q) torus knot tube; the frame comes from the curve point itself so the seam closes.
void add_torus_knot(Primitive& p, float scale, float tube, int p_turns, int q_turns, int segments, int sides) {
  auto curve = [&](float t) {
    const float rr = 2.0f + std::cos(float(q_turns) * t);
    return scale * glm::vec3(rr * std::cos(float(p_turns) * t), -std::sin(float(q_turns) * t), rr * std::sin(float(p_turns) * t));
  };
  add_grid(p, segments, sides, [&](int i, int j) {
    const float t = 2.0f * kPi * float(i) / float(segments);
    const float v = 2.0f * kPi * float(j) / float(sides);
    const glm::vec3 c = curve(t);
    const glm::vec3 tan = glm::normalize(curve(t + 1e-3f) - curve(t - 1e-3f));
    const glm::vec3 nrm = glm::normalize(glm::cross(tan, glm::vec3(0, 1, 0)));
    const glm::vec3 bin = glm::cross(tan, nrm);
    const glm::vec3 n = std::cos(v) * nrm + std::sin(v) * bin;
    return Vertex{c + tube * n, n, {float(i) / float(segments) * 8.0f, float(j) / float(sides)}};
  });
}

// Semicircular arch ring in the XY plane (springing at y = 0), depth along Z.
void add_arch(Primitive& p, float r_in, float r_out, float depth, int segments) {
  const float hz = depth * 0.5f;
  auto ring = [&](float radius, float sign) {  // sign +1: extrados (outward), -1: intrados
    add_grid(p, segments, 1, [&](int i, int j) {
      const float a = kPi * float(i) / float(segments);
      const glm::vec3 dir(std::cos(a), std::sin(a), 0.0f);
      const float z = j == 0 ? -hz : hz;
      return Vertex{radius * dir + glm::vec3(0, 0, z), sign * dir, {float(i) / float(segments) * 3.0f, float(j)}};
    });
  };
  ring(r_out, 1.0f);
  ring(r_in, -1.0f);
  for (float side : {1.0f, -1.0f}) {  // front and back faces
    add_grid(p, segments, 1, [&](int i, int j) {
      const float a = kPi * float(i) / float(segments);
      const float radius = j == 0 ? r_in : r_out;
      const glm::vec3 pos(radius * std::cos(a), radius * std::sin(a), side * hz);
      return Vertex{pos, {0, 0, side}, {pos.x * 0.5f, -pos.y * 0.5f}};
    });
  }
  for (float side : {1.0f, -1.0f})  // feet resting on the capitals
    add_quad(p, {side * r_in, 0, -hz}, {side * (r_out - r_in), 0, 0}, {0, 0, depth}, {0, -1, 0}, 1.0f, 1.0f);
}

// Per-vertex tangents from uv derivatives; w makes cross(N, T) * w point along -dP/dv, i.e. "up" in
// the image (row 0 is the top), the glTF normal-map convention.
void compute_tangents(Primitive& p) {
  const size_t n = p.positions.size();
  std::vector<glm::vec3> du(n, glm::vec3(0.0f)), dv(n, glm::vec3(0.0f));
  for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
    const uint32_t i0 = p.indices[t], i1 = p.indices[t + 1], i2 = p.indices[t + 2];
    const glm::vec3 e1 = p.positions[i1] - p.positions[i0], e2 = p.positions[i2] - p.positions[i0];
    const glm::vec2 w1 = p.uv0[i1] - p.uv0[i0], w2 = p.uv0[i2] - p.uv0[i0];
    const float det = w1.x * w2.y - w2.x * w1.y;
    if (std::abs(det) < 1e-12f) continue;
    const glm::vec3 s = (e1 * w2.y - e2 * w1.y) / det;  // dP/du
    const glm::vec3 r = (e2 * w1.x - e1 * w2.x) / det;  // dP/dv
    for (uint32_t i : {i0, i1, i2}) {
      du[i] += s;
      dv[i] += r;
    }
  }
  p.tangents.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const glm::vec3 nn = p.normals[i];
    glm::vec3 t = du[i] - nn * glm::dot(nn, du[i]);
    if (glm::length(t) < 1e-12f) t = std::abs(nn.x) < 0.9f ? glm::cross(nn, glm::vec3(1, 0, 0)) : glm::cross(nn, glm::vec3(0, 1, 0));
    t = glm::normalize(t);
    const float w = glm::dot(glm::cross(nn, t), -dv[i]) < 0.0f ? -1.0f : 1.0f;
    p.tangents[i] = glm::vec4(t, w);
  }
}

void finish(Primitive& p) {
  p.bounds_min = p.bounds_max = p.positions.at(0);
  for (const glm::vec3& v : p.positions) {
    p.bounds_min = glm::min(p.bounds_min, v);
    p.bounds_max = glm::max(p.bounds_max, v);
  }
}

uint8_t to_u8(float v) { return uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }

constexpr uint32_t kTex = 256;  // procedural texture size, texels

Image make_image(const std::string& name, bool srgb) {
  Image img;
  img.name = name;
  img.width = img.height = kTex;
  img.rgba8.assign(size_t(kTex) * kTex * 4, 255);
  img.srgb = srgb;
  return img;
}

void put(Image& img, uint32_t x, uint32_t y, glm::vec4 c) {
  uint8_t* d = &img.rgba8[(size_t(y) * img.width + x) * 4];
  for (int i = 0; i < 4; ++i) d[i] = to_u8(c[i]);
}

// Tangent-space normal map from a height field h(x, y) in [0, 1] (texels); see compute_tangents for
// the orientation: x follows +u, y follows image-up.
Image normal_map_from_height(const std::string& name, const std::vector<float>& h, float strength) {
  Image img = make_image(name, false);
  auto at = [&](int x, int y) { return h[size_t((y + int(kTex)) % int(kTex)) * kTex + size_t((x + int(kTex)) % int(kTex))]; };
  for (int y = 0; y < int(kTex); ++y)
    for (int x = 0; x < int(kTex); ++x) {
      const float dx = (at(x + 1, y) - at(x - 1, y)) * 0.5f, drow = (at(x, y + 1) - at(x, y - 1)) * 0.5f;
      const glm::vec3 n = glm::normalize(glm::vec3(-dx * strength, drow * strength, 1.0f));
      put(img, uint32_t(x), uint32_t(y), glm::vec4(n * 0.5f + 0.5f, 1.0f));
    }
  return img;
}

// Distance (texels) from (x, y) to the nearest grout line of a w x h cell grid, rows offset by
// `row_shift` texels every other row (running bond).
float grout_distance(int x, int y, int w, int h, int row_shift, int* cell_id) {
  const int row = y / h;
  const int xs = x + ((row & 1) ? row_shift : 0);
  const int col = (xs / w) % (int(kTex) / w);
  *cell_id = row * 64 + col;
  const int lx = xs % w, ly = y % h;
  return float(std::min(std::min(lx, w - 1 - lx), std::min(ly, h - 1 - ly)));
}

// Floor: 4 x 4 tiles per image, alternating cream and slate, glossy tiles, rough grout.
void make_floor_images(Lcg& rng, Image& albedo, Image& normal, Image& mr) {
  albedo = make_image("floor_albedo", true);
  mr = make_image("floor_metal_rough", false);
  std::vector<float> tile_tint(64 * 4), tile_rough(64 * 4);
  for (size_t i = 0; i < tile_tint.size(); ++i) {
    tile_tint[i] = rng.range(0.92f, 1.06f);
    tile_rough[i] = rng.range(0.10f, 0.22f);
  }
  std::vector<float> height(size_t(kTex) * kTex);
  for (uint32_t y = 0; y < kTex; ++y)
    for (uint32_t x = 0; x < kTex; ++x) {
      int cell = 0;
      const float d = grout_distance(int(x), int(y), 64, 64, 0, &cell);
      const bool grout = d < 1.5f;
      const int cx = int(x) / 64, cy = int(y) / 64;
      const glm::vec3 base = ((cx + cy) & 1) ? glm::vec3(0.26f, 0.28f, 0.31f) : glm::vec3(0.86f, 0.82f, 0.74f);
      const float noise = rng.range(0.96f, 1.04f);
      const glm::vec3 c = grout ? glm::vec3(0.45f, 0.43f, 0.40f) : base * tile_tint[size_t(cell) % tile_tint.size()] * noise;
      put(albedo, x, y, glm::vec4(c, 1.0f));
      const float rough = grout ? 0.75f : tile_rough[size_t(cell) % tile_rough.size()];
      put(mr, x, y, glm::vec4(1.0f, rough, 0.0f, 1.0f));  // R unused, G roughness, B metallic
      height[size_t(y) * kTex + x] = std::clamp((d - 0.5f) / 3.0f, 0.0f, 1.0f);  // bevelled tile edges
    }
  normal = normal_map_from_height("floor_normal", height, 2.0f);
}

// Bricks: 64 x 32 texel running bond with recessed mortar.
void make_brick_images(Lcg& rng, Image& albedo, Image& normal) {
  albedo = make_image("brick_albedo", true);
  std::vector<glm::vec3> brick(64 * 8);
  for (glm::vec3& b : brick) b = glm::vec3(rng.range(0.50f, 0.68f), rng.range(0.22f, 0.30f), rng.range(0.15f, 0.21f));
  std::vector<float> height(size_t(kTex) * kTex);
  for (uint32_t y = 0; y < kTex; ++y)
    for (uint32_t x = 0; x < kTex; ++x) {
      int cell = 0;
      const float d = grout_distance(int(x), int(y), 64, 32, 32, &cell);
      const float noise = rng.range(0.9f, 1.1f);
      const glm::vec3 c = d < 2.0f ? glm::vec3(0.72f, 0.70f, 0.64f) * noise : brick[size_t(cell) % brick.size()] * noise;
      put(albedo, x, y, glm::vec4(c, 1.0f));
      height[size_t(y) * kTex + x] = std::clamp((d - 1.0f) / 2.5f, 0.0f, 1.0f);
    }
  normal = normal_map_from_height("brick_normal", height, 1.5f);
}

// Diagonal wooden lattice: opaque bars, transparent holes (alpha-tested).
Image make_lattice_image() {
  Image img = make_image("lattice", true);
  for (uint32_t y = 0; y < kTex; ++y)
    for (uint32_t x = 0; x < kTex; ++x) {
      const float a = float((x + y) % 64), b = float((x + kTex - y) % 64);
      const bool bar = a < 10.0f || b < 10.0f;
      put(img, x, y, bar ? glm::vec4(0.36f, 0.23f, 0.12f, 1.0f) : glm::vec4(0.1f, 0.1f, 0.1f, 0.0f));
    }
  return img;
}

class Builder {
 public:
  Scene s;

  int mesh(const std::string& name, std::vector<Primitive> prims) {
    for (Primitive& p : prims) finish(p);
    s.meshes.push_back({name, std::move(prims)});
    return int(s.meshes.size()) - 1;
  }
  int material(Material m) {
    s.materials.push_back(std::move(m));
    return int(s.materials.size()) - 1;
  }
  int node(const std::string& name, int parent, glm::vec3 t = glm::vec3(0.0f), glm::quat r = glm::quat(1, 0, 0, 0)) {
    Node n;
    n.name = name;
    n.translation = t;
    n.rotation = r;
    n.parent = parent;
    s.nodes.push_back(std::move(n));
    const int i = int(s.nodes.size()) - 1;
    if (parent < 0) {
      s.roots.push_back(i);
    } else {
      s.nodes[size_t(parent)].children.push_back(i);
    }
    return i;
  }
  int mesh_node(const std::string& name, int parent, int mesh_index, glm::vec3 t = glm::vec3(0.0f),
                glm::quat r = glm::quat(1, 0, 0, 0)) {
    const int i = node(name, parent, t, r);
    s.nodes[size_t(i)].mesh = mesh_index;
    return i;
  }
  void light(const std::string& name, int parent, Light l, glm::vec3 pos, glm::vec3 dir = glm::vec3(0, -1, 0)) {
    l.name = name;
    s.lights.push_back(l);
    // Lights shine down their node's -Z.
    const int i = node(name, parent, pos, glm::rotation(glm::vec3(0, 0, -1), glm::normalize(dir)));
    s.nodes[size_t(i)].light = int(s.lights.size()) - 1;
  }
};

Material plain(const std::string& name, glm::vec3 color, float metallic, float roughness) {
  Material m;
  m.name = name;
  m.base_color_factor = glm::vec4(color, 1.0f);
  m.metallic_factor = metallic;
  m.roughness_factor = roughness;
  return m;
}

Material emissive(const std::string& name, glm::vec3 color, float strength) {
  Material m = plain(name, glm::vec3(0.9f), 0.0f, 0.5f);
  m.emissive_factor = color;
  m.emissive_strength = strength;
  return m;
}

glm::vec3 hue(float h) {  // saturated colour for hue h in [0, 1), brightened towards white
  const glm::vec3 c = glm::clamp(glm::abs(glm::mod(h * 6.0f + glm::vec3(0, 4, 2), 6.0f) - 3.0f) - 1.0f, 0.0f, 1.0f);
  return glm::mix(glm::vec3(1.0f), c, 0.6f);
}

}  // namespace

Scene make_default_scene() {
  Builder b;
  Scene& s = b.s;
  s.name = "default";
  s.source = "embedded";
  Lcg rng(0x7e55e7a5eedull);

  // Images and materials.
  Image floor_albedo, floor_normal, floor_mr, brick_albedo, brick_normal;
  make_floor_images(rng, floor_albedo, floor_normal, floor_mr);
  make_brick_images(rng, brick_albedo, brick_normal);
  s.images = {floor_albedo, floor_normal, floor_mr, brick_albedo, brick_normal, make_lattice_image()};
  enum { kFloorAlbedo, kFloorNormal, kFloorMr, kBrickAlbedo, kBrickNormal, kLattice };
  auto tex = [](int image, SamplerDesc sampler = {}) {
    TextureRef r;
    r.image = image;
    r.sampler = sampler;
    return r;
  };

  Material floor_m = plain("floor_tiles", glm::vec3(1.0f), 0.0f, 1.0f);  // roughness from the texture, 0.1-0.22
  floor_m.base_color = tex(kFloorAlbedo);
  floor_m.metallic_roughness = tex(kFloorMr);
  floor_m.normal = tex(kFloorNormal);
  const int m_floor = b.material(floor_m);
  Material wall_m = plain("brick_wall", glm::vec3(1.0f), 0.0f, 0.85f);
  wall_m.base_color = tex(kBrickAlbedo);
  wall_m.normal = tex(kBrickNormal);
  wall_m.normal.scale = 0.8f;
  const int m_wall = b.material(wall_m);
  const int m_stone = b.material(plain("stone", {0.82f, 0.78f, 0.70f}, 0.0f, 0.55f));
  Material arch_m = plain("arch_brick", glm::vec3(0.95f), 0.0f, 0.8f);
  SamplerDesc arch_sampler;
  arch_sampler.wrap_v = Wrap::ClampToEdge;
  arch_m.base_color = tex(kBrickAlbedo, arch_sampler);
  const int m_arch = b.material(arch_m);
  const int m_lamp = b.material(emissive("lamp_warm", {1.0f, 0.72f, 0.40f}, 6.0f));
  const int m_panel = b.material(emissive("panel_cool", {0.35f, 0.60f, 1.0f}, 4.0f));
  const int m_core = b.material(emissive("core_glow", {1.0f, 0.30f, 0.80f}, 10.0f));
  Material glass_m = plain("glass", {0.85f, 0.95f, 1.0f}, 0.0f, 0.05f);
  glass_m.base_color_factor.w = 0.3f;
  glass_m.alpha_mode = AlphaMode::Blend;
  glass_m.double_sided = true;
  const int m_glass = b.material(glass_m);
  const int m_gold = b.material(plain("gold", {1.0f, 0.78f, 0.34f}, 1.0f, 0.25f));
  const int m_water = b.material(plain("water", {0.10f, 0.25f, 0.35f}, 0.0f, 0.05f));
  Material lattice_m = plain("lattice", glm::vec3(1.0f), 0.0f, 0.7f);
  SamplerDesc lattice_sampler;
  lattice_sampler.mag = Filter::Nearest;
  lattice_sampler.mip = MipFilter::Nearest;
  lattice_m.base_color = tex(kLattice, lattice_sampler);
  lattice_m.alpha_mode = AlphaMode::Mask;
  lattice_m.alpha_cutoff = 0.5f;
  lattice_m.double_sided = true;
  const int m_lattice = b.material(lattice_m);
  const int m_wood = b.material(plain("crate_wood", {0.55f, 0.38f, 0.20f}, 0.0f, 0.7f));
  const int m_bronze = b.material(plain("bronze", {0.70f, 0.45f, 0.30f}, 1.0f, 0.35f));

  // Floor: 30 x 30 m, 32 x 32 cells, one tile image per 2 m.
  Primitive floor;
  floor.material = m_floor;
  add_quad(floor, {-15, 0, -15}, {30, 0, 0}, {0, 0, 30}, {0, 1, 0}, 15.0f, 15.0f, 32, 32);
  compute_tangents(floor);
  b.mesh_node("floor", -1, b.mesh("floor", {floor}));

  // Walls: 6 m high, 0.5 m thick, on three sides; the south side (+Z) is a 1 m parapet, so the default
  // camera (which frames the bounds from +Z) looks into the courtyard.
  Primitive walls;
  walls.material = m_wall;
  add_box(walls, {-15.5f, 0, -15.5f}, {15.5f, 6, -15}, 2.0f);
  add_box(walls, {-15.5f, 0, 15}, {15.5f, 1, 15.5f}, 2.0f);
  add_box(walls, {-15.5f, 0, -15}, {-15, 6, 15}, 2.0f);
  add_box(walls, {15, 0, -15}, {15.5f, 6, 15}, 2.0f);
  compute_tangents(walls);
  b.mesh_node("walls", -1, b.mesh("walls", {walls}));

  // Colonnades at x = +-9: 9 columns each, 3 m apart, arches between them, a beam on top.
  const float col_x = 9.0f, col_step = 3.0f, col_z0 = -12.0f;
  Primitive column;
  column.material = m_stone;
  add_box(column, {-0.45f, 0, -0.45f}, {0.45f, 0.3f, 0.45f});
  add_cylinder(column, 0.3f, 0.3f, 3.7f, 24, 16);
  add_box(column, {-0.4f, 3.7f, -0.4f}, {0.4f, 4.0f, 0.4f});
  const int mesh_column = b.mesh("column", {column});
  // West side: one node drawing all columns with EXT_mesh_gpu_instancing.
  const int west = b.mesh_node("colonnade_west", -1, mesh_column, {-col_x, 0, 0});
  for (int k = 0; k < 9; ++k)
    s.nodes[size_t(west)].instances.push_back(glm::translate(glm::mat4(1.0f), {0, 0, col_z0 + col_step * float(k)}));
  // East side: one node per column, sharing the mesh.
  const int east = b.node("colonnade_east", -1, {col_x, 0, 0});
  for (int k = 0; k < 9; ++k) b.mesh_node("column_e" + std::to_string(k), east, mesh_column, {0, 0, col_z0 + col_step * float(k)});

  Primitive arch;
  arch.material = m_arch;
  add_arch(arch, 1.1f, 1.5f, 0.7f, 48);
  const int mesh_arch = b.mesh("arch", {arch});
  const int arches = b.node("arches", -1);
  const glm::quat span_z = glm::angleAxis(kPi / 2, glm::vec3(0, 1, 0));
  for (int side = 0; side < 2; ++side)
    for (int k = 0; k < 8; ++k) {
      const float x = side ? col_x : -col_x, z = col_z0 + col_step * (float(k) + 0.5f);
      b.mesh_node("arch_" + std::to_string(side) + "_" + std::to_string(k), arches, mesh_arch, {x, 4.0f, z}, span_z);
    }
  Primitive beams;
  beams.material = m_stone;
  add_box(beams, {-col_x - 0.4f, 5.5f, -12.5f}, {-col_x + 0.4f, 6.0f, 12.5f});
  add_box(beams, {col_x - 0.4f, 5.5f, -12.5f}, {col_x + 0.4f, 6.0f, 12.5f});
  b.mesh_node("entablature", -1, b.mesh("entablature", {beams}));

  // Glowing lamps hanging under each arch.
  Primitive lamp;
  lamp.material = m_lamp;
  add_sphere(lamp, glm::vec3(0.0f), 0.18f, 32, 16);
  const int mesh_lamp = b.mesh("lamp", {lamp});
  const int lamps = b.node("lamps", -1);
  for (int side = 0; side < 2; ++side)
    for (int k = 0; k < 8; ++k) {
      const float x = side ? col_x : -col_x, z = col_z0 + col_step * (float(k) + 0.5f);
      b.mesh_node("lamp_" + std::to_string(side) + "_" + std::to_string(k), lamps, mesh_lamp, {x, 4.6f, z});
    }

  // Steps at the back and scattered crates.
  Primitive steps;
  steps.material = m_stone;
  // Stacked slabs, each shallower than the one below, so no two faces overlap.
  for (int k = 0; k < 4; ++k)
    add_box(steps, {-4.0f, 0.2f * float(k), -15.0f}, {4.0f, 0.2f * float(k + 1), -11.0f - 0.6f * float(k)});
  b.mesh_node("steps", -1, b.mesh("steps", {steps}));
  Primitive crates;
  crates.material = m_wood;
  for (int k = 0; k < 10; ++k) {
    const float size = rng.range(0.6f, 1.2f);
    float x = rng.range(-7.5f, 7.5f), z = rng.range(-9.0f, 6.0f);
    if (std::abs(x) < 3.5f && std::abs(z) < 3.5f) x += x < 0 ? -3.5f : 3.5f;  // keep the fountain clear
    add_box(crates, {x - size / 2, 0, z - size / 2}, {x + size / 2, size, z + size / 2}, 0.5f);
  }
  b.mesh_node("crates", -1, b.mesh("crates", {crates}));

  // Fountain: basin rim, water, pedestal (three primitives of one mesh), a glowing core above it and
  // the animated ring spinning around the core.
  Primitive rim, water, pedestal;
  rim.material = m_stone;
  add_torus(rim, 2.2f, 0.25f, 64, 16, false);
  for (glm::vec3& v : rim.positions) v.y += 0.25f;
  water.material = m_water;
  add_disc(water, 2.2f, 0.15f, 32, 8, 1.0f);
  pedestal.material = m_stone;
  add_cylinder(pedestal, 0.4f, 0.0f, 1.0f, 24, 4);
  add_disc(pedestal, 0.4f, 1.0f, 24, 1, 1.0f);
  const int fountain = b.mesh_node("fountain", -1, b.mesh("fountain", {rim, water, pedestal}));
  Primitive core;
  core.material = m_core;
  add_sphere(core, glm::vec3(0.0f), 0.35f, 64, 32);
  b.mesh_node("core", fountain, b.mesh("core", {core}), {0, 2.0f, 0});
  Primitive ring;
  ring.material = m_gold;
  add_torus(ring, 0.7f, 0.12f, 96, 24, true);
  const int spinner = b.mesh_node("spinner", fountain, b.mesh("spinner", {ring}), {0, 2.0f, 0});

  // Bronze knots on pedestals in the four corners.
  Primitive knot, plinth;
  knot.material = m_bronze;
  add_torus_knot(knot, 0.25f, 0.12f, 2, 3, 256, 12);
  plinth.material = m_stone;
  add_box(plinth, {-0.6f, 0, -0.6f}, {0.6f, 1.0f, 0.6f});
  const int mesh_knot = b.mesh("knot", {knot}), mesh_plinth = b.mesh("plinth", {plinth});
  for (int k = 0; k < 4; ++k) {
    const glm::vec3 at((k & 1) ? 12.5f : -12.5f, 0, (k & 2) ? 12.5f : -12.5f);
    const int pn = b.mesh_node("statue_plinth_" + std::to_string(k), -1, mesh_plinth, at);
    const glm::quat upright = glm::angleAxis(float(k) * 0.7f, glm::vec3(0, 1, 0)) * glm::angleAxis(kPi / 2, glm::vec3(1, 0, 0));
    b.mesh_node("statue_" + std::to_string(k), pn, mesh_knot, {0, 1.9f, 0}, upright);
  }

  // Emissive panels on the inner wall faces, two per wall, facing the courtyard.
  Primitive panel;
  panel.material = m_panel;
  add_quad(panel, {-0.75f, 0.6f, 0}, {1.5f, 0, 0}, {0, -1.2f, 0}, {0, 0, 1}, 1.0f, 1.0f);
  const int mesh_panel = b.mesh("panel", {panel});
  const int panels = b.node("panels", -1);
  for (int w = 0; w < 4; ++w) {
    if (w == 2) continue;  // the south parapet is too low for panels
    const glm::quat face = glm::angleAxis(float(w) * kPi / 2, glm::vec3(0, 1, 0));  // +Z rotated to face inward
    for (int k = 0; k < 2; ++k) {
      const glm::vec3 local(k ? 5.0f : -5.0f, 2.8f, -14.98f);
      b.mesh_node("panel_" + std::to_string(w) + "_" + std::to_string(k), panels, mesh_panel, face * local, face);
    }
  }

  // Lattice screens behind the colonnades (alpha-tested, double-sided).
  Primitive lattice;
  lattice.material = m_lattice;
  add_quad(lattice, {0, 3.0f, -2.0f}, {0, 0, 4.0f}, {0, -3.0f, 0}, {1, 0, 0}, 2.0f, 1.5f, 4, 3);
  const int mesh_lattice = b.mesh("lattice", {lattice});
  b.mesh_node("lattice_west", -1, mesh_lattice, {-12.0f, 0, 0});
  b.mesh_node("lattice_east", -1, mesh_lattice, {12.0f, 0, 0}, glm::angleAxis(kPi, glm::vec3(0, 1, 0)));

  // Camera at eye height near the south wall, looking north into the courtyard, slightly down.
  Camera cam;
  cam.name = "main";
  cam.yfov_rad = 0.9f;
  cam.znear = 0.1f;
  cam.zfar = 200.0f;
  s.cameras.push_back(cam);
  const int cam_node = b.node("camera", -1, {0, 1.7f, 12.0f}, glm::angleAxis(-0.07f, glm::vec3(1, 0, 0)));
  s.nodes[size_t(cam_node)].camera = 0;

  // Lights: 256 finite-range point and spot lights plus a directional sun.
  const int lights = b.node("lights", -1);
  Light sun;
  sun.type = LightType::Directional;
  sun.color = {1.0f, 0.88f, 0.72f};
  sun.intensity = 1.5f;
  b.light("sun", lights, sun, {0, 20, 0}, {-0.3f, -0.85f, -0.45f});
  auto point = [](glm::vec3 color, float candela, float range_m) {
    Light l;
    l.type = LightType::Point;
    l.color = color;
    l.intensity = candela;
    l.range = range_m;
    return l;
  };
  auto spot = [&](glm::vec3 color, float candela, float range_m, float inner, float outer) {
    Light l = point(color, candela, range_m);
    l.type = LightType::Spot;
    l.inner_cone_rad = inner;
    l.outer_cone_rad = outer;
    return l;
  };
  int count = 0;
  auto id = [&](const char* kind) { return std::string(kind) + "_" + std::to_string(count++); };
  for (int side = 0; side < 2; ++side)  // 16 lamps under the arches
    for (int k = 0; k < 8; ++k) {
      const float x = side ? col_x : -col_x, z = col_z0 + col_step * (float(k) + 0.5f);
      b.light(id("arch_lamp"), lights, point({1.0f, 0.75f, 0.45f}, 8.0f, 5.0f), {x, 4.3f, z});
    }
  for (int side = 0; side < 2; ++side)  // 18 spots on the columns' courtyard side, aimed at the floor
    for (int k = 0; k < 9; ++k) {
      const float sx = side ? 1.0f : -1.0f, z = col_z0 + col_step * float(k);
      b.light(id("column_spot"), lights, spot({1.0f, 0.9f, 0.8f}, 40.0f, 8.0f, 0.35f, 0.6f),
              {sx * (col_x - 0.5f), 3.5f, z}, {-sx * 0.6f, -1.0f, 0.0f});
    }
  for (int w = 0; w < 4; ++w) {  // 48 wall-washer spots, 12 per wall, tilted inward
    const glm::quat face = glm::angleAxis(float(w) * kPi / 2, glm::vec3(0, 1, 0));
    for (int k = 0; k < 12; ++k) {
      const glm::vec3 pos = face * glm::vec3(-13.75f + 2.5f * float(k), 5.2f, -14.5f);
      const glm::vec3 dir = face * glm::vec3(0.0f, -1.0f, 0.55f);
      b.light(id("wall_spot"), lights, spot(hue(float(k) / 12.0f), 60.0f, 10.0f, 0.3f, 0.55f), pos, dir);
    }
  }
  for (int k = 0; k < 8; ++k) {  // 8 cool lights around the fountain basin
    const float a = 2.0f * kPi * float(k) / 8.0f;
    b.light(id("fountain"), lights, point({0.5f, 0.8f, 1.0f}, 4.0f, 3.0f), {2.6f * std::cos(a), 0.4f, 2.6f * std::sin(a)});
  }
  for (int side = 0; side < 2; ++side)  // 22 along the walkways behind the colonnades
    for (int k = 0; k < 11; ++k) {
      const float x = side ? 12.8f : -12.8f, z = -12.5f + 2.5f * float(k);
      b.light(id("walkway"), lights, point({1.0f, 0.85f, 0.6f}, 6.0f, 4.0f), {x, 3.0f, z});
    }
  for (int i = 0; i < 12; ++i)  // 144 coloured lights floating over the courtyard
    for (int j = 0; j < 12; ++j) {
      const glm::vec3 pos(-13.2f + 2.4f * float(j), rng.range(0.6f, 2.5f), -13.2f + 2.4f * float(i));
      b.light(id("float"), lights, point(hue(rng.next()), rng.range(3.0f, 6.0f), rng.range(2.5f, 4.5f)), pos);
    }

  // Glass pane between the camera and the courtyard, drawn last (it blends over everything).
  Primitive glass;
  glass.material = m_glass;
  add_quad(glass, {-1.5f, 2.8f, 0}, {3.0f, 0, 0}, {0, -2.5f, 0}, {0, 0, 1}, 1.0f, 1.0f, 2, 2);
  b.mesh_node("glass", -1, b.mesh("glass", {glass}), {0, 0, 6.0f});

  // Animation: the ring spins once about Y and bobs +-0.15 m, looping every 4 s.
  Animation anim;
  anim.name = "spin_and_bob";
  AnimChannel rot;
  rot.node = spinner;
  rot.path = AnimPath::Rotation;
  rot.interp = AnimInterp::Linear;
  for (int k = 0; k <= 4; ++k) {
    const glm::quat q = glm::angleAxis(float(k) * kPi / 2, glm::vec3(0, 1, 0));
    rot.times.push_back(float(k));
    rot.values.push_back({q.x, q.y, q.z, q.w});
  }
  AnimChannel bob;
  bob.node = spinner;
  bob.path = AnimPath::Translation;
  bob.interp = AnimInterp::CubicSpline;
  for (int k = 0; k <= 4; ++k) {
    // y = 2 + 0.15 sin(pi t / 2); tangents are dy/dt (glTF scales them by the keyframe spacing).
    const float t = float(k);
    const float y = 2.0f + 0.15f * std::sin(kPi * t / 2), dy = 0.15f * (kPi / 2) * std::cos(kPi * t / 2);
    bob.times.push_back(t);
    bob.values.push_back({0, dy, 0, 0});
    bob.values.push_back({0, y, 0, 0});
    bob.values.push_back({0, dy, 0, 0});
  }
  // Camera 1 ("dolly"): tracks sideways across the courtyard while panning against the motion, so
  // camera motion blur has translation and rotation to show. Added last, so camera 0 and every draw
  // are as before; its channels share the 4 s loop.
  Camera dolly;
  dolly.name = "dolly";
  dolly.yfov_rad = 0.9f;
  dolly.znear = 0.1f;
  dolly.zfar = 200.0f;
  s.cameras.push_back(dolly);
  const int dolly_node = b.node("camera_dolly", -1, {-3.0f, 1.7f, 9.0f}, glm::angleAxis(0.4f, glm::vec3(0, 1, 0)));
  s.nodes[size_t(dolly_node)].camera = 1;
  AnimChannel track, pan;
  track.node = pan.node = dolly_node;
  track.path = AnimPath::Translation;
  pan.path = AnimPath::Rotation;
  track.interp = pan.interp = AnimInterp::Linear;
  for (int k = 0; k <= 2; ++k) {
    const float t = 2.0f * float(k), side = k == 1 ? 1.0f : -1.0f;  // -3 m -> +3 m -> -3 m
    track.times.push_back(t);
    track.values.push_back({3.0f * side, 1.7f, 9.0f, 0});
    const glm::quat q = glm::angleAxis(-0.4f * side, glm::vec3(0, 1, 0)) * glm::angleAxis(-0.07f, glm::vec3(1, 0, 0));
    pan.times.push_back(t);
    pan.values.push_back({q.x, q.y, q.z, q.w});
  }
  anim.channels = {rot, bob, track, pan};
  s.animations.push_back(std::move(anim));
  return std::move(b.s);
}

}  // namespace tessera
