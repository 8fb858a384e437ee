#include "media.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "sim/common.h"

#ifdef TESSERA_HAVE_OPENVDB
#include <dlfcn.h>
#endif

namespace tessera {

namespace {

std::string where(const std::string& src, const toml::node& n) {
  return src + ":" + std::to_string(n.source().begin.line);
}

struct Reader {
  std::string src;
  const toml::table& t;
  std::string table_name;
  std::set<std::string> used;

  const toml::node* get(const std::string& k) {
    used.insert(k);
    return t.get(k);
  }
  std::string loc(const toml::node& n) const { return where(src, n); }
  float number(const std::string& k, float def, float lo, float hi, const char* why = nullptr) {
    const toml::node* n = get(k);
    if (!n) return def;
    std::optional<double> v = n->value<double>();
    if (!n->is_number() || !v) throw InputError(loc(*n) + ": " + table_name + "." + k + ": expected a number");
    if (!std::isfinite(*v) || *v < lo || *v > hi) {
      std::ostringstream s;
      s << loc(*n) << ": " << table_name << "." << k << " = " << *v << ": "
        << (why ? why : "out of range") << " (allowed " << lo << " .. " << hi << ")";
      throw InputError(s.str());
    }
    return float(*v);
  }
  glm::vec3 vec3(const std::string& k, glm::vec3 def, float lo, float hi, const char* why = nullptr) {
    const toml::node* n = get(k);
    if (!n) return def;
    const toml::array* a = n->as_array();
    if (!a || a->size() != 3) throw InputError(loc(*n) + ": " + table_name + "." + k + ": expected an array of three numbers");
    glm::vec3 out;
    for (int i = 0; i < 3; ++i) {
      const toml::node& e = *a->get(size_t(i));
      std::optional<double> v = e.value<double>();
      if (!e.is_number() || !v) throw InputError(loc(*n) + ": " + table_name + "." + k + ": expected an array of three numbers");
      if (!std::isfinite(*v) || *v < lo || *v > hi) {
        std::ostringstream s;
        s << loc(*n) << ": " << table_name << "." << k << "[" << i << "] = " << *v << ": " << (why ? why : "out of range")
          << " (allowed " << lo << " .. " << hi << ")";
        throw InputError(s.str());
      }
      out[i] = float(*v);
    }
    return out;
  }
  std::string string(const std::string& k, const std::string& def) {
    const toml::node* n = get(k);
    if (!n) return def;
    if (!n->is_string()) throw InputError(loc(*n) + ": " + table_name + "." + k + ": expected a string");
    return *n->value<std::string>();
  }
  void finish() const {
    for (const auto& [k, v] : t)
      if (!used.count(std::string(k.str())))
        throw InputError(where(src, v) + ": " + table_name + ": unknown key '" + std::string(k.str()) + "'");
  }
};

constexpr float kBig = 1e30f;      // coefficients: any finite non-negative value
constexpr float kWorld = 1e7f;     // positions, m

const toml::table& as_table(const std::string& src, const toml::node& n, const std::string& name) {
  const toml::table* t = n.as_table();
  if (!t) throw InputError(where(src, n) + ": " + name + ": expected a table");
  return *t;
}

}  // namespace

bool have_openvdb() {
#ifdef TESSERA_HAVE_OPENVDB
  return true;
#else
  return false;
#endif
}

std::shared_ptr<const DenseGrid> load_vdb_grid(const std::string& path, const std::string& grid_name) {
#ifdef TESSERA_HAVE_OPENVDB
  // libopenvdb is about three quarters of every process's dynamic-linking start-up (docs/fidelity.md),
  // and only .vdb media need it: it lives in a module (workloads/volume/vdb_module.cpp) loaded on first use.
  using LoadFn = int (*)(const char*, const char*, DenseGrid*, std::string*);
  static const std::pair<LoadFn, std::string> fn = []() -> std::pair<LoadFn, std::string> {
    void* h = dlopen(TESSERA_VDB_MODULE, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      // A copied binary: the module next to the executable.
      std::error_code ec;
      const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
      if (!ec) h = dlopen((exe.parent_path() / std::filesystem::path(TESSERA_VDB_MODULE).filename()).c_str(), RTLD_NOW | RTLD_LOCAL);
    }
    if (!h) return {nullptr, dlerror()};
    auto f = reinterpret_cast<LoadFn>(dlsym(h, "tessera_vdb_load_grid"));
    if (!f) return {nullptr, dlerror()};
    return {f, ""};
  }();
  if (!fn.first) throw InputError(path + ": cannot load Tessera's OpenVDB module " TESSERA_VDB_MODULE " (" + fn.second + ")");
  auto out = std::make_shared<DenseGrid>();
  std::string error;
  if (fn.first(path.c_str(), grid_name.c_str(), out.get(), &error) != 0) throw InputError(error);
  return out;
#else
  (void)grid_name;
  throw InputError(path + ": this build of Tessera has no OpenVDB (install libopenvdb-dev and rebuild)");
#endif
}

Media parse_media_text(const std::string& text, const std::string& src, const std::string& base_dir) {
  toml::table root;
  try {
    root = toml::parse(text, src);
  } catch (const toml::parse_error& e) {
    throw InputError(src + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description()));
  }
  Media m;
  m.source = src;
  for (const auto& [k, v] : root) {
    const std::string key(k.str());
    if (key == "fog" || key == "volume") {
      const toml::array* arr = v.as_array();
      if (!arr || !arr->is_array_of_tables())
        throw InputError(where(src, v) + ": " + key + ": expected [[" + key + "]] tables");
      for (const toml::node& e : *arr) {
        Reader r{src, as_table(src, e, key), key, {}};
        if (key == "fog") {
          FogLayer f;
          f.sigma_a = r.number("sigma_a", f.sigma_a, 0.0f, kBig, "a coefficient must be non-negative");
          f.sigma_s = r.number("sigma_s", f.sigma_s, 0.0f, kBig, "a coefficient must be non-negative");
          f.g = r.number("g", f.g, -1.0f, 1.0f);
          f.emission = r.vec3("emission", f.emission, 0.0f, kBig, "emission must be non-negative");
          f.height_falloff = r.number("height_falloff", f.height_falloff, 0.0f, 100.0f, "a falloff must be non-negative");
          f.base_height_m = r.number("base_height_m", f.base_height_m, -kWorld, kWorld);
          r.finish();
          if (m.fog.size() == kMaxFogLayers)
            throw InputError(where(src, e) + ": fog: at most " + std::to_string(kMaxFogLayers) + " layers");
          m.fog.push_back(f);
        } else {
          DensityVolume d;
          const toml::node* shape_node = r.t.get("shape");
          const std::string shape = r.string("shape", "box");
          if (shape != "box" && shape != "sphere")
            throw InputError(where(src, shape_node ? *shape_node : e) + ": volume.shape = '" + shape + "': expected \"box\" or \"sphere\"");
          d.shape = shape == "box" ? VolumeShape::Box : VolumeShape::Sphere;
          d.density = r.number("density", d.density, 0.0f, kBig, "density must be non-negative");
          d.sigma_a = r.number("sigma_a", d.sigma_a, 0.0f, kBig, "a coefficient must be non-negative");
          d.sigma_s = r.number("sigma_s", d.sigma_s, 0.0f, kBig, "a coefficient must be non-negative");
          d.g = r.number("g", d.g, -1.0f, 1.0f);
          d.emission = r.vec3("emission", d.emission, 0.0f, kBig, "emission must be non-negative");
          if (const toml::node* nn = r.get("noise")) {
            Reader nr{src, as_table(src, *nn, "volume.noise"), "volume.noise", {}};
            d.noise = true;
            d.noise_frequency = nr.number("frequency", d.noise_frequency, 1e-6f, 1e6f, "must be positive");
            d.noise_octaves = uint32_t(nr.number("octaves", float(d.noise_octaves), 1.0f, 8.0f));
            d.noise_seed = uint32_t(nr.number("seed", float(d.noise_seed), 0.0f, 4294967295.0f));
            nr.finish();
          }
          const toml::node* vdb_node = r.t.get("vdb");
          const std::string vdb = r.string("vdb", "");
          const toml::node* grid_node = r.t.get("grid");
          const std::string grid = r.string("grid", "density");
          if (vdb.empty() && grid_node) throw InputError(where(src, *grid_node) + ": volume.grid: needs volume.vdb");
          const bool has_min = r.t.get("min") != nullptr, has_max = r.t.get("max") != nullptr;
          if (d.shape == VolumeShape::Box) {
            for (const char* k : {"center", "radius"})
              if (const toml::node* n = r.t.get(k))
                throw InputError(where(src, *n) + ": volume." + k + ": only for shape = \"sphere\" (a box has min and max)");
            d.min = r.vec3("min", d.min, -kWorld, kWorld);
            d.max = r.vec3("max", d.max, -kWorld, kWorld);
          } else {
            for (const char* k : {"min", "max"})
              if (const toml::node* n = r.t.get(k))
                throw InputError(where(src, *n) + ": volume." + k + ": only for shape = \"box\" (a sphere has center and radius)");
            d.center = r.vec3("center", d.center, -kWorld, kWorld);
            d.radius = r.number("radius", d.radius, 1e-6f, kWorld, "a radius must be positive");
          }
          if (!vdb.empty()) {
            if (d.shape != VolumeShape::Box)
              throw InputError(where(src, *vdb_node) + ": volume.vdb: needs shape = \"box\"");
            const std::filesystem::path p = std::filesystem::path(vdb).is_absolute() ? std::filesystem::path(vdb)
                                                                                        : std::filesystem::path(base_dir) / vdb;
            try {
              d.grid = load_vdb_grid(p.string(), grid);
            } catch (const InputError& e) {
              throw InputError(where(src, *vdb_node) + ": volume.vdb: " + e.what());
            }
            // Without min/max the grid sits where its own transform puts it.
            if (!has_min && !has_max) {
              d.min = d.grid->world_min;
              d.max = d.grid->world_max;
            }
          }
          if (d.shape == VolumeShape::Box && !(d.min.x < d.max.x && d.min.y < d.max.y && d.min.z < d.max.z))
            throw InputError(where(src, e) + ": volume: min must be below max on every axis (an empty box)");
          r.finish();
          if (m.volumes.size() == kMaxVolumes)
            throw InputError(where(src, e) + ": volume: at most " + std::to_string(kMaxVolumes) + " volumes");
          size_t grids = 0;
          for (const auto& o : m.volumes) grids += o.grid ? 1 : 0;
          if (d.grid && grids == kMaxGrids)
            throw InputError(where(src, e) + ": volume.vdb: at most " + std::to_string(kMaxGrids) + " OpenVDB grids");
          m.volumes.push_back(d);
        }
      }
    } else if (key == "clouds") {
      Reader r{src, as_table(src, v, "clouds"), "clouds", {}};
      CloudLayer c;
      c.bottom_m = r.number("bottom_m", c.bottom_m, 0.0f, 1e5f);
      c.top_m = r.number("top_m", c.top_m, 0.0f, 1e5f);
      c.coverage = r.number("coverage", c.coverage, 0.0f, 1.0f);
      c.type = r.number("type", c.type, 0.0f, 1.0f);
      c.sigma_s = r.number("sigma_s", c.sigma_s, 0.0f, kBig, "a coefficient must be non-negative");
      c.sigma_a = r.number("sigma_a", c.sigma_a, 0.0f, kBig, "a coefficient must be non-negative");
      c.wind = r.vec3("wind", c.wind, -1e4f, 1e4f);
      r.finish();
      if (!(c.top_m > c.bottom_m))
        throw InputError(where(src, v) + ": clouds: top_m must be above bottom_m");
      m.clouds = c;
    } else {
      throw InputError(where(src, v) + ": unknown table '" + key + "' (media files have [[fog]], [[volume]] and [clouds])");
    }
  }
  return m;
}

Media load_media_file(const std::string& path) {
  const std::filesystem::path p(path);
  if (p.extension() != ".toml") throw InputError("--media: expected a .toml file or 'none', got '" + path + "'");
  std::ifstream f(p, std::ios::binary);
  if (!f) throw InputError(path + ": cannot read the media file");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_media_text(ss.str(), path, p.parent_path().string());
}

Media default_media() {
  Media m;
  m.source = "default";
  // Light ground fog: 1/e every ~7 m of height above the floor.
  FogLayer fog;
  fog.sigma_a = 0.002f;
  fog.sigma_s = 0.012f;
  fog.g = 0.4f;
  fog.height_falloff = 0.15f;
  fog.base_height_m = 0.0f;
  m.fog.push_back(fog);
  // A smoke column behind the fountain: noisy, mostly scattering, a little forward.
  DensityVolume smoke;
  smoke.shape = VolumeShape::Box;
  smoke.min = {2.5f, 0.0f, -7.5f};
  smoke.max = {5.5f, 9.0f, -4.5f};
  smoke.density = 1.0f;
  smoke.sigma_a = 0.05f;
  smoke.sigma_s = 0.7f;
  smoke.g = 0.2f;
  smoke.noise = true;
  smoke.noise_frequency = 0.9f;
  smoke.noise_octaves = 4;
  smoke.noise_seed = 7;
  m.volumes.push_back(smoke);
  CloudLayer c;
  c.bottom_m = 1500.0f;
  c.top_m = 3500.0f;
  c.coverage = 0.55f;
  c.type = 0.6f;
  c.sigma_s = 0.04f;
  c.sigma_a = 0.0f;
  c.wind = {12.0f, 0.0f, 4.0f};
  m.clouds = c;
  return m;
}

bool ray_box(const glm::vec3& o, const glm::vec3& d, const glm::vec3& lo, const glm::vec3& hi, float& t0, float& t1) {
  t0 = -INFINITY;
  t1 = INFINITY;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0f) {
      if (o[i] < lo[i] || o[i] > hi[i]) return false;
      continue;
    }
    const float inv = 1.0f / d[i];
    float a = (lo[i] - o[i]) * inv, b = (hi[i] - o[i]) * inv;
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 <= t1;
}

bool ray_sphere(const glm::vec3& o, const glm::vec3& d, const glm::vec3& c, float r, float& t0, float& t1) {
  const glm::vec3 oc = o - c;
  const float b = glm::dot(oc, d);
  const float dd = glm::dot(d, d);
  const float cc = glm::dot(oc, oc) - r * r;
  const float disc = b * b - dd * cc;
  if (!(disc >= 0.0f) || dd == 0.0f) return false;
  const float s = std::sqrt(disc);
  t0 = (-b - s) / dd;
  t1 = (-b + s) / dd;
  return true;
}

namespace {
inline uint32_t hash3(int x, int y, int z, uint32_t seed) {
  uint32_t h = uint32_t(x) * 0x8da6b343u ^ uint32_t(y) * 0xd8163841u ^ uint32_t(z) * 0xcb1ab31fu ^ seed * 0x9e3779b9u;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}
inline float lattice(int x, int y, int z, uint32_t seed) { return float(hash3(x, y, z, seed) >> 8) * (1.0f / 16777216.0f); }
float value_noise(const glm::vec3& p, uint32_t seed) {
  const glm::vec3 f = glm::floor(p);
  const glm::ivec3 i(f);
  glm::vec3 t = p - f;
  t = t * t * (3.0f - 2.0f * t);
  auto L = [&](int a, int b, int c) { return lattice(i.x + a, i.y + b, i.z + c, seed); };
  const float x00 = L(0, 0, 0) + (L(1, 0, 0) - L(0, 0, 0)) * t.x, x10 = L(0, 1, 0) + (L(1, 1, 0) - L(0, 1, 0)) * t.x;
  const float x01 = L(0, 0, 1) + (L(1, 0, 1) - L(0, 0, 1)) * t.x, x11 = L(0, 1, 1) + (L(1, 1, 1) - L(0, 1, 1)) * t.x;
  const float y0 = x00 + (x10 - x00) * t.y, y1 = x01 + (x11 - x01) * t.y;
  return y0 + (y1 - y0) * t.z;
}
}  // namespace

float value_noise_fbm(const glm::vec3& p, uint32_t octaves, uint32_t seed) {
  float sum = 0.0f, amp = 0.5f, norm = 0.0f, freq = 1.0f;
  for (uint32_t o = 0; o < octaves; ++o) {
    sum += amp * value_noise(p * freq, seed + o * 1013u);
    norm += amp;
    amp *= 0.5f;
    freq *= 2.03f;
  }
  return norm > 0.0f ? sum / norm : 0.0f;
}

}  // namespace tessera
