// Scenes: real glTF files load with the documented counts, broken files fail cleanly, the default scene
// is deterministic and complete, and the GLB export reproduces it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>
#include <nlohmann/json.hpp>

#include "sim/common.h"
#include "sim/scene.h"
#include "tests/test_support.h"

namespace tessera {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// ---------------------------------------------------------------------------------------------
// Helpers

void expect_input_error(const std::string& path, const std::string& needle = "") {
  try {
    load_gltf(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(path + ": ", 0), 0u) << "message does not start with the path: " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "message has a newline: " << m;
    if (!needle.empty()) {
      EXPECT_NE(m.find(needle), std::string::npos) << "expected '" << needle << "' in: " << m;
    }
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type for " << path << ": " << e.what();
  }
}

void write_bytes(const std::string& path, const void* data, size_t n) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(static_cast<const char*>(data), std::streamsize(n));
  ASSERT_TRUE(f.good()) << path;
}

std::vector<uint8_t> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

bool finite(glm::vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

void expect_sane_bounds(const SceneInstant& in) {
  ASSERT_FALSE(in.draws.empty());
  EXPECT_TRUE(finite(in.bounds_min) && finite(in.bounds_max));
  for (int a = 0; a < 3; ++a) EXPECT_LT(in.bounds_min[a], in.bounds_max[a]);
  for (const DrawItem& d : in.draws) {
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(d.world_min[a], d.world_max[a]);
      EXPECT_GE(d.world_min[a], in.bounds_min[a]);
      EXPECT_LE(d.world_max[a], in.bounds_max[a]);
    }
  }
}

// A valid one-triangle glTF whose buffer lives in a .bin beside it; tests break one thing at a time.
struct MiniGltf {
  json j;
  std::vector<float> positions = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::vector<uint16_t> indices = {0, 1, 2};
};

// The .bin: positions, then indices, padded to 4 bytes.
std::vector<uint8_t> mini_bin(const MiniGltf& g) {
  std::vector<uint8_t> bin(g.positions.size() * 4 + g.indices.size() * 2);
  std::memcpy(bin.data(), g.positions.data(), g.positions.size() * 4);
  std::memcpy(bin.data() + g.positions.size() * 4, g.indices.data(), g.indices.size() * 2);
  while (bin.size() % 4) bin.push_back(0);
  return bin;
}

MiniGltf mini(const std::string& name) {
  MiniGltf g;
  const size_t pos_bytes = g.positions.size() * 4, index_bytes = g.indices.size() * 2;
  json& j = g.j;
  j["asset"] = {{"version", "2.0"}};
  j["buffers"] = json::array({{{"uri", name + ".bin"}, {"byteLength", mini_bin(g).size()}}});
  j["bufferViews"] = json::array({{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", pos_bytes}},
                                  {{"buffer", 0}, {"byteOffset", pos_bytes}, {"byteLength", index_bytes}}});
  j["accessors"] = json::array({{{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"},
                                 {"min", {0, 0, 0}}, {"max", {1, 1, 0}}},
                                {{"bufferView", 1}, {"componentType", 5123}, {"count", 3}, {"type", "SCALAR"}}});
  j["meshes"] = json::array({{{"primitives", json::array({{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}})}}});
  j["nodes"] = json::array({{{"mesh", 0}}});
  j["scenes"] = json::array({{{"nodes", {0}}}});
  j["scene"] = 0;
  return g;
}

// Writes <tmp>/scene_mini/<name>.gltf and its .bin; returns the .gltf path.
std::string write_mini(const std::string& name, const MiniGltf& g) {
  const std::string dir = test::tmp_dir("scene_mini");
  const std::vector<uint8_t> bin = mini_bin(g);
  write_bytes(dir + "/" + name + ".bin", bin.data(), bin.size());
  const std::string path = dir + "/" + name + ".gltf";
  const std::string text = g.j.dump();
  write_bytes(path, text.data(), text.size());
  return path;
}

// Deterministic bytes for the garbage tests.
std::vector<uint8_t> lcg_bytes(size_t n, uint64_t seed) {
  std::vector<uint8_t> out(n);
  for (uint8_t& b : out) {
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    b = uint8_t(seed >> 56);
  }
  return out;
}

// FNV-1a over everything a renderer reads, so two scenes can be compared for bit-identity.
struct Hasher {
  uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, size_t n) {
    const auto* b = static_cast<const uint8_t*>(p);
    for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    size_t n = v.size();
    bytes(&n, sizeof n);
    if (n) bytes(v.data(), n * sizeof(T));
  }
  template <class T>
  void pod(const T& v) {
    bytes(&v, sizeof v);
  }
};

uint64_t fingerprint(const Scene& s) {
  Hasher h;
  for (const Mesh& m : s.meshes)
    for (const Primitive& p : m.primitives) {
      h.vec(p.positions);
      h.vec(p.normals);
      h.vec(p.tangents);
      h.vec(p.uv0);
      h.vec(p.uv1);
      h.vec(p.colors);
      h.vec(p.indices);
      h.pod(p.material);
      h.pod(p.bounds_min);
      h.pod(p.bounds_max);
    }
  for (const Image& i : s.images) {
    h.vec(i.rgba8);
    h.pod(i.width);
    h.pod(i.srgb);
  }
  for (const Material& m : s.materials) {
    h.pod(m.base_color_factor);
    h.pod(m.emissive_factor);
    h.pod(m.emissive_strength);
    h.pod(m.roughness_factor);
    h.pod(m.alpha_mode);
    h.pod(m.base_color.image);
    h.pod(m.normal.image);
  }
  for (const Light& l : s.lights) {
    h.pod(l.type);
    h.pod(l.color);
    h.pod(l.intensity);
    h.pod(l.range);
  }
  for (const Node& n : s.nodes) {
    h.pod(n.translation);
    h.pod(n.rotation);
    h.pod(n.scale);
    h.pod(n.mesh);
    h.pod(n.light);
    h.vec(n.children);
    h.vec(n.instances);
  }
  for (const Animation& a : s.animations)
    for (const AnimChannel& c : a.channels) {
      h.vec(c.times);
      h.vec(c.values);
      h.pod(c.node);
    }
  h.vec(s.roots);
  return h.h;
}

// ---------------------------------------------------------------------------------------------
// Real third-party scenes (counts from /work/shared/scenes/README.md)

struct RealScene {
  const char* rel;
  size_t triangles;  // drawn
  size_t lights;
  int opaque, mask, blend;
};

class RealScenes : public ::testing::TestWithParam<RealScene> {};

TEST_P(RealScenes, LoadsWithDocumentedCounts) {
  const RealScene& c = GetParam();
  const std::string path = test::scene_path(c.rel);
  TESSERA_REQUIRE_SCENE(path);
  const Scene s = load_gltf(path);
  EXPECT_EQ(s.triangle_count(), c.triangles);
  EXPECT_EQ(s.lights.size(), c.lights);
  int modes[3] = {0, 0, 0};
  for (const Material& m : s.materials) ++modes[int(m.alpha_mode)];
  EXPECT_EQ(modes[0], c.opaque);
  EXPECT_EQ(modes[1], c.mask);
  EXPECT_EQ(modes[2], c.blend);
  EXPECT_EQ(s.source, path);
  EXPECT_EQ(s.name, fs::path(path).stem().string());
  const SceneInstant in = s.evaluate(0.0f);
  EXPECT_EQ(in.lights.size(), c.lights);
  expect_sane_bounds(in);
  size_t drawn = 0;
  for (const DrawItem& d : in.draws) drawn += s.meshes[size_t(d.mesh)].primitives[size_t(d.primitive)].index_count() / 3;
  EXPECT_EQ(drawn, c.triangles);
  for (const Mesh& m : s.meshes)
    for (const Primitive& p : m.primitives) {
      EXPECT_EQ(p.normals.size(), p.positions.size());
      EXPECT_EQ(p.index_count() % 3, 0u);
      for (uint32_t i : p.indices) ASSERT_LT(i, p.vertex_count());
    }
  for (const Image& img : s.images) EXPECT_EQ(img.rgba8.size(), size_t(img.width) * img.height * 4);
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, RealScenes,
    ::testing::Values(RealScene{"DamagedHelmet/glTF-Binary/DamagedHelmet.glb", 15452, 0, 1, 0, 0},
                      RealScene{"AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb", 61, 0, 2, 3, 1},
                      RealScene{"StainedGlassLamp/glTF-JPG-PNG/StainedGlassLamp.gltf", 35132, 0, 4, 2, 2},
                      RealScene{"LightsPunctualLamp/glTF/LightsPunctualLamp.gltf", 6000, 5, 2, 0, 1},
                      RealScene{"MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb", 1040409, 0, 98, 0, 0},
                      RealScene{"SimpleInstancing/glTF/SimpleInstancing.gltf", 1500, 0, 0, 0, 0},
                      RealScene{"SimpleInstancing/glTF-Binary/SimpleInstancing.glb", 1500, 0, 0, 0, 0},
                      RealScene{"Duck/glTF/Duck.gltf", 4212, 0, 1, 0, 0},
                      RealScene{"Duck/glTF-Binary/Duck.glb", 4212, 0, 1, 0, 0},
                      RealScene{"BoxTextured/glTF/BoxTextured.gltf", 12, 0, 1, 0, 0},
                      RealScene{"BoxTextured/glTF-Binary/BoxTextured.glb", 12, 0, 1, 0, 0},
                      RealScene{"Box/glTF/Box.gltf", 12, 0, 1, 0, 0},
                      RealScene{"Box/glTF-Binary/Box.glb", 12, 0, 1, 0, 0}),
    [](const ::testing::TestParamInfo<RealScene>& info) {
      std::string n = info.param.rel;
      for (char& ch : n)
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      return n;
    });

TEST(RealSceneDetails, BoxBoundsAreTheUnitCube) {
  const std::string path = test::scene_path("Box/glTF-Binary/Box.glb");
  TESSERA_REQUIRE_SCENE(path);
  const SceneInstant in = load_gltf(path).evaluate(0.0f);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(in.bounds_min[a], -0.5f, 1e-5f);
    EXPECT_NEAR(in.bounds_max[a], 0.5f, 1e-5f);
  }
}

TEST(RealSceneDetails, SimpleInstancingDrawsEveryInstance) {
  const std::string path = test::scene_path("SimpleInstancing/glTF/SimpleInstancing.gltf");
  TESSERA_REQUIRE_SCENE(path);
  const Scene s = load_gltf(path);
  const SceneInstant in = s.evaluate(0.0f);
  ASSERT_EQ(in.draws.size(), 125u);
  // Instances are distinct placements of the same primitive.
  EXPECT_NE(in.draws[0].world, in.draws[1].world);
  EXPECT_EQ(in.draws[0].mesh, in.draws[124].mesh);
}

TEST(RealSceneDetails, TexturesAreTaggedSrgbByUse) {
  const std::string path = test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
  TESSERA_REQUIRE_SCENE(path);
  const Scene s = load_gltf(path);
  ASSERT_EQ(s.materials.size(), 1u);
  const Material& m = s.materials[0];
  ASSERT_GE(m.base_color.image, 0);
  ASSERT_GE(m.normal.image, 0);
  ASSERT_GE(m.emissive.image, 0);
  EXPECT_TRUE(s.images[size_t(m.base_color.image)].srgb);
  EXPECT_TRUE(s.images[size_t(m.emissive.image)].srgb);
  EXPECT_FALSE(s.images[size_t(m.normal.image)].srgb);
  EXPECT_GT(glm::length(m.emissive_factor), 0.0f);
}

TEST(RealSceneDetails, LoadingPrintsNothing) {
  const std::string path = test::scene_path("BoxTextured/glTF/BoxTextured.gltf");
  TESSERA_REQUIRE_SCENE(path);
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  load_gltf(path);
  try {
    load_gltf(test::tmp_dir("scene_quiet") + "/missing.gltf");
  } catch (const InputError&) {
  }
  EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}

// ---------------------------------------------------------------------------------------------
// Small hand-made files: what the loader converts

TEST(MiniGltf, ValidTriangleLoads) {
  const Scene s = load_gltf(write_mini("valid", mini("valid")));
  EXPECT_EQ(s.triangle_count(), 1u);
  ASSERT_EQ(s.meshes.size(), 1u);
  const Primitive& p = s.meshes[0].primitives[0];
  // No NORMAL: flat normals, CCW triangle in the XY plane faces +Z.
  ASSERT_EQ(p.normals.size(), 3u);
  EXPECT_NEAR(p.normals[0].z, 1.0f, 1e-6f);
  EXPECT_EQ(p.bounds_max, glm::vec3(1, 1, 0));
}

// A scene's files stay in its folder (contract): a buffer URI that climbs out with ../ or is absolute is
// bad input naming the URI, unless allowed; ../ that stays inside is fine.
TEST(MiniGltf, UrisOutsideTheSceneFolderAreRefused) {
  const std::string root = test::tmp_dir("scene_outside");
  fs::create_directories(root + "/scene/sub");
  MiniGltf g = mini("x");
  const std::vector<uint8_t> bin = mini_bin(g);
  write_bytes(root + "/outside.bin", bin.data(), bin.size());
  write_bytes(root + "/scene/inside.bin", bin.data(), bin.size());
  auto write_with_uri = [&](const std::string& name, const std::string& uri) {
    g.j["buffers"][0]["uri"] = uri;
    const std::string path = root + "/scene/" + name + ".gltf", text = g.j.dump();
    write_bytes(path, text.data(), text.size());
    return path;
  };
  const std::string climbs = write_with_uri("climbs", "../outside.bin");
  expect_input_error(climbs, "'../outside.bin' leaves the scene's folder");
  expect_input_error(climbs, "--allow-outside-files");
  EXPECT_EQ(load_gltf(climbs, GltfOptions{true}).triangle_count(), 1u) << "allowed when asked";
  expect_input_error(write_with_uri("absolute", "/etc/hostname"), "'/etc/hostname' is an absolute path");
  expect_input_error(write_with_uri("deep", "sub/../../../../../../etc/hostname"), "leaves the scene's folder");
  EXPECT_EQ(load_gltf(write_with_uri("stays", "sub/../inside.bin")).triangle_count(), 1u) << "../ inside the folder";
  // A URI found only relative to the current directory (tinygltf's fallback) is not found.
  write_bytes("tessera_cwd_only.bin", bin.data(), bin.size());
  expect_input_error(write_with_uri("cwd", "tessera_cwd_only.bin"), "not found");
  fs::remove("tessera_cwd_only.bin");
}

TEST(MiniGltf, StripsAndFansBecomeTriangleLists) {
  for (int mode : {5, 6}) {
    MiniGltf g = mini("mode" + std::to_string(mode));
    // A quad, vertex order suited to each mode.
    g.positions = mode == 5 ? std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}
                            : std::vector<float>{0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    g.indices = {0, 1, 2, 3};
    g.j["accessors"][0]["count"] = 4;
    g.j["accessors"][1]["count"] = 4;
    g.j["bufferViews"][0]["byteLength"] = 48;
    g.j["bufferViews"][1] = {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 8}};
    g.j["buffers"][0]["byteLength"] = 56;
    g.j["meshes"][0]["primitives"][0]["mode"] = mode;
    const Scene s = load_gltf(write_mini("mode" + std::to_string(mode), g));
    EXPECT_EQ(s.triangle_count(), 2u) << "mode " << mode;
    const Primitive& p = s.meshes[0].primitives[0];
    // Every triangle keeps the first one's orientation (+Z here, after the flat-normal expansion).
    for (size_t v = 0; v < p.normals.size(); ++v) EXPECT_GT(p.normals[v].z, 0.0f) << "mode " << mode;
  }
}

TEST(MiniGltf, PointsAndLinesDrawNothing) {
  for (int mode : {0, 1, 3}) {
    MiniGltf g = mini("points" + std::to_string(mode));
    g.j["meshes"][0]["primitives"][0]["mode"] = mode;
    const Scene s = load_gltf(write_mini("points" + std::to_string(mode), g));
    EXPECT_EQ(s.triangle_count(), 0u);
  }
}

TEST(MiniGltf, SparseAccessorOverridesBase) {
  MiniGltf g = mini("sparse");
  // Sparse: vertex 2 replaced by (0, 2, 0). Indices (1 ubyte, padded) and values appended to the buffer.
  g.positions.insert(g.positions.end(), {0, 2, 0});  // values at byte 36
  g.indices = {0, 1, 2, 2};                          // index 2 (as ushort) at byte 48 + 6
  // Layout: positions 0..35, sparse value 36..47, indices 48..55 (3 used + the sparse index at 54).
  g.j["bufferViews"][0]["byteLength"] = 36;
  g.j["bufferViews"][1] = {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 6}};
  g.j["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 36}, {"byteLength", 12}});
  g.j["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 54}, {"byteLength", 2}});
  g.j["buffers"][0]["byteLength"] = 56;
  g.j["accessors"][0]["sparse"] = {{"count", 1},
                                   {"indices", {{"bufferView", 3}, {"componentType", 5123}}},
                                   {"values", {{"bufferView", 2}}}};
  g.j["accessors"][0]["max"] = {1, 2, 0};
  const Scene s = load_gltf(write_mini("sparse", g));
  const Primitive& p = s.meshes[0].primitives[0];
  EXPECT_EQ(p.bounds_max, glm::vec3(1, 2, 0));
}

// ---------------------------------------------------------------------------------------------
// Broken files: every one is an InputError naming the file, on one line

TEST(BrokenFiles, MissingAndEmpty) {
  const std::string dir = test::tmp_dir("scene_broken");
  expect_input_error(dir + "/does_not_exist.glb", "not found");
  expect_input_error(dir + "/does_not_exist.gltf", "not found");
  for (const char* name : {"/empty.glb", "/empty.gltf"}) {
    write_bytes(dir + name, "", 0);
    expect_input_error(dir + name, "empty");
  }
  expect_input_error(dir, "directory");
}

TEST(BrokenFiles, TruncatedGlb) {
  const std::string dir = test::tmp_dir("scene_broken");
  std::vector<std::vector<uint8_t>> sources;
  const std::string full = dir + "/full_default.glb";
  export_glb(make_default_scene(), full);
  sources.push_back(read_bytes(full));
  const std::string box = test::scene_path("BoxTextured/glTF-Binary/BoxTextured.glb");
  if (fs::exists(box)) sources.push_back(read_bytes(box));
  for (size_t k = 0; k < sources.size(); ++k) {
    const std::vector<uint8_t>& b = sources[k];
    ASSERT_GT(b.size(), 200u);
    for (size_t cut : {size_t(3), size_t(4), size_t(11), size_t(12), size_t(19), size_t(20), size_t(21), size_t(100),
                       b.size() / 3, b.size() / 2, b.size() - 8, b.size() - 1}) {
      const std::string path = dir + "/trunc" + std::to_string(k) + "_" + std::to_string(cut) + ".glb";
      write_bytes(path, b.data(), cut);
      expect_input_error(path);
    }
  }
}

TEST(BrokenFiles, RandomBytes) {
  const std::string dir = test::tmp_dir("scene_broken");
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    std::vector<uint8_t> b = lcg_bytes(4096, seed);
    write_bytes(dir + "/random.glb", b.data(), b.size());
    expect_input_error(dir + "/random.glb");
    write_bytes(dir + "/random.gltf", b.data(), b.size());
    expect_input_error(dir + "/random.gltf");
    // Valid magic, garbage after it.
    std::memcpy(b.data(), "glTF", 4);
    write_bytes(dir + "/random_magic.glb", b.data(), b.size());
    expect_input_error(dir + "/random_magic.glb");
  }
  // A valid GLB header whose JSON chunk is garbage.
  std::vector<uint8_t> b = read_bytes(dir + "/random_magic.glb");
  const uint32_t header[5] = {0x46546C67u, 2u, 4096u, 4096u - 20u, 0x4E4F534Au};
  std::memcpy(b.data(), header, sizeof header);
  write_bytes(dir + "/garbage_json.glb", b.data(), b.size());
  expect_input_error(dir + "/garbage_json.glb");
}

TEST(BrokenFiles, BadJsonText) {
  const std::string dir = test::tmp_dir("scene_broken");
  const std::string text = R"({"asset": {"version": "2.0"}, "nodes": [ {"mesh": 0} )";
  write_bytes(dir + "/bad_syntax.gltf", text.data(), text.size());
  expect_input_error(dir + "/bad_syntax.gltf");
  const std::string not_gltf = R"([1, 2, 3])";
  write_bytes(dir + "/not_object.gltf", not_gltf.data(), not_gltf.size());
  expect_input_error(dir + "/not_object.gltf");
}

// Each case edits one thing in the valid mini file.
struct Breakage {
  const char* name;
  const char* needle;
  void (*edit)(MiniGltf&);
};

class BrokenMini : public ::testing::TestWithParam<Breakage> {};

TEST_P(BrokenMini, IsRejected) {
  const Breakage& c = GetParam();
  MiniGltf g = mini(c.name);
  c.edit(g);
  expect_input_error(write_mini(c.name, g), c.needle);
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, BrokenMini,
    ::testing::Values(
        Breakage{"accessor_bufferview_range", "bufferView", [](MiniGltf& g) { g.j["accessors"][0]["bufferView"] = 9; }},
        Breakage{"accessor_count_range", "exceeds", [](MiniGltf& g) { g.j["accessors"][0]["count"] = 100; }},
        Breakage{"accessor_offset_range", "exceeds", [](MiniGltf& g) { g.j["accessors"][0]["byteOffset"] = 4; }},
        Breakage{"bufferview_range", "exceeds", [](MiniGltf& g) { g.j["bufferViews"][0]["byteLength"] = 1000; }},
        Breakage{"bufferview_buffer_index", "buffer", [](MiniGltf& g) { g.j["bufferViews"][0]["buffer"] = 3; }},
        Breakage{"indices_accessor_index", "accessor", [](MiniGltf& g) { g.j["meshes"][0]["primitives"][0]["indices"] = 7; }},
        Breakage{"position_accessor_index", "accessor",
                 [](MiniGltf& g) { g.j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 7; }},
        Breakage{"node_mesh_index", "mesh", [](MiniGltf& g) { g.j["nodes"][0]["mesh"] = 5; }},
        Breakage{"scene_node_index", "node", [](MiniGltf& g) { g.j["scenes"][0]["nodes"] = {4}; }},
        Breakage{"material_index", "material", [](MiniGltf& g) { g.j["meshes"][0]["primitives"][0]["material"] = 2; }},
        Breakage{"index_out_of_range", "index 7", [](MiniGltf& g) { g.indices[2] = 7; }},
        Breakage{"nan_position", "accessor 0",
                 [](MiniGltf& g) { g.positions[4] = std::numeric_limits<float>::quiet_NaN(); }},
        Breakage{"inf_position", "NaN or infinite",
                 [](MiniGltf& g) { g.positions[0] = std::numeric_limits<float>::infinity(); }},
        Breakage{"node_cycle", "cycle",
                 [](MiniGltf& g) {
                   g.j["nodes"] = json::array({{{"mesh", 0}, {"children", {1}}}, {{"children", {0}}}});
                   g.j.erase("scenes");
                   g.j.erase("scene");
                 }},
        Breakage{"node_two_parents", "two parents",
                 [](MiniGltf& g) {
                   g.j["nodes"] = json::array({{{"children", {2}}}, {{"children", {2}}}, {{"mesh", 0}}});
                   g.j["scenes"][0]["nodes"] = {0, 1};
                 }},
        Breakage{"node_self_child", "own child", [](MiniGltf& g) { g.j["nodes"][0]["children"] = {0}; }},
        Breakage{"required_extension", "KHR_draco_mesh_compression",
                 [](MiniGltf& g) {
                   g.j["extensionsUsed"] = {"KHR_draco_mesh_compression"};
                   g.j["extensionsRequired"] = {"KHR_draco_mesh_compression"};
                 }},
        Breakage{"orthographic_camera", "unsupported",
                 [](MiniGltf& g) {
                   g.j["cameras"] = json::array(
                       {{{"type", "orthographic"}, {"orthographic", {{"xmag", 1}, {"ymag", 1}, {"znear", 0.1}, {"zfar", 10}}}}});
                   g.j["nodes"][0]["camera"] = 0;
                 }},
        Breakage{"position_component_type", "componentType",
                 [](MiniGltf& g) {
                   g.j["accessors"][0]["componentType"] = 5123;
                   g.j["accessors"][0]["count"] = 3;
                 }},
        Breakage{"index_type", "SCALAR", [](MiniGltf& g) { g.j["accessors"][1]["type"] = "VEC3"; g.j["accessors"][1]["count"] = 1; }},
        Breakage{"triangle_count_multiple", "multiple of 3",
                 [](MiniGltf& g) { g.j["accessors"][1]["count"] = 2; }},
        Breakage{"texture_source_index", "image",
                 [](MiniGltf& g) {
                   g.j["textures"] = json::array({{{"source", 3}}});
                   g.j["materials"] = json::array({{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}});
                 }},
        Breakage{"material_texture_index", "texture",
                 [](MiniGltf& g) {
                   g.j["materials"] = json::array({{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 4}}}}}}});
                   g.j["meshes"][0]["primitives"][0]["material"] = 0;
                 }},
        Breakage{"missing_bin", "", [](MiniGltf& g) { g.j["buffers"][0]["uri"] = "no_such_file.bin"; }},
        Breakage{"missing_image", "image",
                 [](MiniGltf& g) { g.j["images"] = json::array({{{"uri", "no_such_image.png"}}}); }},
        Breakage{"light_index", "light",
                 [](MiniGltf& g) { g.j["nodes"][0]["extensions"] = {{"KHR_lights_punctual", {{"light", 3}}}}; }},
        Breakage{"animation_target", "node",
                 [](MiniGltf& g) {
                   g.j["animations"] = json::array(
                       {{{"samplers", json::array({{{"input", 1}, {"output", 0}}})},
                         {"channels", json::array({{{"sampler", 0}, {"target", {{"node", 9}, {"path", "translation"}}}}})}}});
                 }}),
    [](const ::testing::TestParamInfo<Breakage>& info) { return std::string(info.param.name); });

// ---------------------------------------------------------------------------------------------
// Animation sampling and evaluation on a hand-built scene

Scene one_node_scene(AnimPath path, AnimInterp interp, std::vector<float> times, std::vector<glm::vec4> values) {
  Scene s;
  Primitive p;
  p.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  p.normals.assign(3, glm::vec3(0, 0, 1));
  p.bounds_max = {1, 1, 0};
  s.meshes.push_back({"tri", {p}});
  Node n;
  n.mesh = 0;
  s.nodes.push_back(n);
  s.roots = {0};
  AnimChannel c;
  c.node = 0;
  c.path = path;
  c.interp = interp;
  c.times = std::move(times);
  c.values = std::move(values);
  s.animations.push_back({"a", {c}});
  return s;
}

glm::vec3 origin_at(const Scene& s, float t) { return glm::vec3(s.evaluate(t).draws.at(0).world[3]); }

TEST(Animation, LinearStepAndLooping) {
  const Scene lin = one_node_scene(AnimPath::Translation, AnimInterp::Linear, {0, 2}, {{0, 0, 0, 0}, {2, 0, 0, 0}});
  EXPECT_FLOAT_EQ(lin.animations[0].duration_s(), 2.0f);
  EXPECT_NEAR(origin_at(lin, 0.5f).x, 0.5f, 1e-6f);
  EXPECT_NEAR(origin_at(lin, 1.0f).x, 1.0f, 1e-6f);
  EXPECT_NEAR(origin_at(lin, 3.0f).x, 1.0f, 1e-6f);   // loops over its 2 s duration
  EXPECT_NEAR(origin_at(lin, -0.5f).x, 1.5f, 1e-6f);  // negative times wrap too
  const Scene step = one_node_scene(AnimPath::Translation, AnimInterp::Step, {0, 1, 2},
                                    {{0, 0, 0, 0}, {5, 0, 0, 0}, {9, 0, 0, 0}});
  EXPECT_EQ(origin_at(step, 0.99f).x, 0.0f);
  EXPECT_EQ(origin_at(step, 1.5f).x, 5.0f);
}

TEST(Animation, CubicSplineAndSlerp) {
  // Zero tangents: the Hermite midpoint is the average of the two values.
  const Scene cub = one_node_scene(AnimPath::Translation, AnimInterp::CubicSpline, {0, 1},
                                   {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 4, 0, 0}, {0, 0, 0, 0}});
  EXPECT_NEAR(origin_at(cub, 0.5f).y, 2.0f, 1e-5f);
  EXPECT_NEAR(origin_at(cub, 0.25f).y, 4.0f * (3 * 0.0625f - 2 * 0.015625f), 1e-5f);
  const glm::quat q90 = glm::angleAxis(glm::radians(90.0f), glm::vec3(0, 1, 0));
  Scene rot = one_node_scene(AnimPath::Rotation, AnimInterp::Linear, {0, 1}, {{0, 0, 0, 1}, {q90.x, q90.y, q90.z, q90.w}});
  rot.nodes[0].translation = {0, 0, 0};
  const glm::mat4 w = rot.evaluate(0.5f).draws.at(0).world;
  const glm::vec3 x_axis = glm::vec3(w * glm::vec4(1, 0, 0, 0));
  // 45 degrees about +Y takes +X to (cos 45, 0, -sin 45).
  EXPECT_NEAR(x_axis.x, std::sqrt(0.5f), 1e-5f);
  EXPECT_NEAR(x_axis.z, -std::sqrt(0.5f), 1e-5f);
}

TEST(Evaluate, HierarchyInstancesLightsAndCameras) {
  Scene s;
  Primitive p;
  p.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  p.normals.assign(3, glm::vec3(0, 0, 1));
  p.bounds_max = {1, 1, 0};
  s.meshes.push_back({"tri", {p}});
  s.lights.push_back(Light{});
  s.cameras.push_back(Camera{});
  Node parent, child, lit;
  parent.translation = {10, 0, 0};
  parent.children = {1, 2};
  child.parent = lit.parent = 0;
  child.mesh = 0;
  child.scale = {2, 2, 2};
  child.instances = {glm::mat4(1.0f), glm::translate(glm::mat4(1.0f), {0, 0, 5})};
  lit.light = 0;
  lit.camera = 0;
  lit.rotation = glm::angleAxis(glm::radians(-90.0f), glm::vec3(1, 0, 0));  // -Z turned to -Y
  s.nodes = {parent, child, lit};
  s.roots = {0};
  EXPECT_EQ(s.triangle_count(), 2u);
  const SceneInstant in = s.evaluate(0.0f);
  ASSERT_EQ(in.draws.size(), 2u);
  EXPECT_EQ(in.draws[0].world_min, glm::vec3(10, 0, 0));
  EXPECT_EQ(in.draws[0].world_max, glm::vec3(12, 2, 0));
  EXPECT_EQ(in.draws[1].world_min, glm::vec3(10, 0, 10));  // instance offset scaled by the node
  EXPECT_EQ(in.bounds_max, glm::vec3(12, 2, 10));
  ASSERT_EQ(in.lights.size(), 1u);
  EXPECT_EQ(in.lights[0].position, glm::vec3(10, 0, 0));
  EXPECT_NEAR(in.lights[0].direction.y, -1.0f, 1e-6f);
  ASSERT_EQ(in.cameras.size(), 1u);
  EXPECT_EQ(glm::vec3(in.cameras[0].world[3]), glm::vec3(10, 0, 0));
}

// ---------------------------------------------------------------------------------------------
// The default scene

std::string file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// Deterministic across processes, not only across two calls in one (which would share any static state):
// two separate `tessera scene export` processes and this one write the same bytes.
TEST(DefaultScene, IsDeterministic) {
  const Scene a = make_default_scene(), b = make_default_scene();
  EXPECT_EQ(fingerprint(a), fingerprint(b));
  const std::string dir = test::tmp_dir("scene_determinism");
  export_glb(a, dir + "/here.glb");
  for (const char* name : {"p1.glb", "p2.glb"}) {
    const std::string cmd = std::string("'") + TESSERA_BINARY + "' scene export --out '" + dir + "/" + name + "' >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
  const std::string here = file_bytes(dir + "/here.glb");
  ASSERT_GT(here.size(), 1000000u) << "the default scene's GLB holds its 50k+ triangles";
  EXPECT_TRUE(here == file_bytes(dir + "/p1.glb")) << "another process exported different bytes";
  EXPECT_TRUE(here == file_bytes(dir + "/p2.glb")) << "another process exported different bytes";
  EXPECT_EQ(a.triangle_count(), b.triangle_count());
  EXPECT_EQ(a.name, "default");
  EXPECT_EQ(a.source, "embedded");
}

TEST(DefaultScene, HasTheAdvertisedContent) {
  const Scene s = make_default_scene();
  const size_t tris = s.triangle_count();
  EXPECT_GE(tris, 50000u);
  EXPECT_LE(tris, 150000u);
  const SceneInstant in = s.evaluate(0.0f);
  expect_sane_bounds(in);
  for (int a : {0, 2}) {
    EXPECT_GE(in.bounds_min[a], -15.6f);
    EXPECT_LE(in.bounds_max[a], 15.6f);
  }
  EXPECT_GE(in.lights.size(), 200u);
  int finite_range = 0, directional = 0;
  for (const WorldLight& l : in.lights) {
    if (l.light.type == LightType::Directional) {
      ++directional;
    } else {
      EXPECT_GT(l.light.range, 0.0f);
      ++finite_range;
    }
  }
  EXPECT_EQ(finite_range, 256);
  EXPECT_EQ(directional, 1);
  bool bright_emissive = false, glass = false, mask = false;
  for (const Material& m : s.materials) {
    bright_emissive |= glm::length(m.emissive_factor) > 0.0f && m.emissive_strength > 1.0f;
    glass |= m.alpha_mode == AlphaMode::Blend && m.double_sided && std::abs(m.base_color_factor.w - 0.3f) < 0.05f;
    mask |= m.alpha_mode == AlphaMode::Mask;
  }
  EXPECT_TRUE(bright_emissive);
  EXPECT_TRUE(glass);
  EXPECT_TRUE(mask);
  ASSERT_EQ(in.cameras.size(), 2u);
  EXPECT_NEAR(glm::distance(glm::vec3(in.cameras[0].world[3]), glm::vec3(0, 1.7f, 12)), 0.0f, 0.5f);
  // Camera 1 tracks sideways and pans (for camera motion blur): -3 m at t = 0, +3 m at t = 2 s.
  EXPECT_NEAR(glm::distance(glm::vec3(in.cameras[1].world[3]), glm::vec3(-3, 1.7f, 9)), 0.0f, 1e-5f);
  const SceneInstant later = s.evaluate(2.0f);
  EXPECT_NEAR(glm::distance(glm::vec3(later.cameras[1].world[3]), glm::vec3(3, 1.7f, 9)), 0.0f, 1e-5f);
  EXPECT_EQ(later.cameras[0].world, in.cameras[0].world);  // camera 0 does not move
  ASSERT_EQ(s.animations.size(), 1u);
  EXPECT_NEAR(s.animations[0].duration_s(), 4.0f, 1e-6f);
  bool instanced = false;
  for (const Node& n : s.nodes) instanced |= !n.instances.empty();
  EXPECT_TRUE(instanced);
}

TEST(DefaultScene, AnimatedNodeMoves) {
  const Scene s = make_default_scene();
  const int target = s.animations.at(0).channels.at(0).node;
  const SceneInstant a = s.evaluate(0.0f), b = s.evaluate(1.0f), c = s.evaluate(4.0f);
  auto world_of = [&](const SceneInstant& in) {
    for (const DrawItem& d : in.draws)
      if (d.node == target) return d.world;
    ADD_FAILURE() << "animated node draws nothing";
    return glm::mat4(1.0f);
  };
  EXPECT_NE(world_of(a), world_of(b));
  // 4 s later the loop is back where it started.
  const glm::mat4 wa = world_of(a), wc = world_of(c);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(wa[i][j], wc[i][j], 1e-5f);
}

TEST(DefaultScene, GeometryIsWellFormed) {
  const Scene s = make_default_scene();
  for (const Mesh& m : s.meshes)
    for (const Primitive& p : m.primitives) {
      SCOPED_TRACE(m.name);
      ASSERT_FALSE(p.positions.empty());
      ASSERT_EQ(p.normals.size(), p.positions.size());
      ASSERT_EQ(p.uv0.size(), p.positions.size());
      ASSERT_GE(p.material, 0);
      const Material& mat = s.materials[size_t(p.material)];
      if (mat.normal.image >= 0) {
        ASSERT_EQ(p.tangents.size(), p.positions.size());
      }
      for (const glm::vec3& n : p.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-4f);
      ASSERT_EQ(p.indices.size() % 3, 0u);
      // glTF front faces: CCW seen from the side the normals point to.
      for (size_t t = 0; t < p.indices.size(); t += 3) {
        const uint32_t i0 = p.indices[t], i1 = p.indices[t + 1], i2 = p.indices[t + 2];
        ASSERT_LT(std::max({i0, i1, i2}), p.vertex_count());
        const glm::vec3 face = glm::cross(p.positions[i1] - p.positions[i0], p.positions[i2] - p.positions[i0]);
        if (glm::length(face) < 1e-9f) continue;
        ASSERT_GT(glm::dot(face, p.normals[i0] + p.normals[i1] + p.normals[i2]), 0.0f) << "triangle " << t / 3;
      }
    }
  for (const Image& img : s.images) {
    EXPECT_EQ(img.width, 256u);
    EXPECT_EQ(img.rgba8.size(), size_t(img.width) * img.height * 4);
  }
}

// ---------------------------------------------------------------------------------------------
// Export round trip

void expect_same_texture(const TextureRef& a, const TextureRef& b) {
  EXPECT_EQ(a.image, b.image);
  EXPECT_EQ(a.texcoord, b.texcoord);
  EXPECT_EQ(a.scale, b.scale);
  EXPECT_EQ(a.sampler.mag, b.sampler.mag);
  EXPECT_EQ(a.sampler.min, b.sampler.min);
  EXPECT_EQ(a.sampler.mip, b.sampler.mip);
  EXPECT_EQ(a.sampler.wrap_u, b.sampler.wrap_u);
  EXPECT_EQ(a.sampler.wrap_v, b.sampler.wrap_v);
}

void expect_same_scene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.triangle_count(), b.triangle_count());
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t i = 0; i < a.materials.size(); ++i) {
    SCOPED_TRACE("material " + std::to_string(i));
    const Material &x = a.materials[i], &y = b.materials[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.base_color_factor, y.base_color_factor);
    EXPECT_EQ(x.metallic_factor, y.metallic_factor);
    EXPECT_EQ(x.roughness_factor, y.roughness_factor);
    EXPECT_EQ(x.emissive_factor, y.emissive_factor);
    EXPECT_EQ(x.emissive_strength, y.emissive_strength);
    EXPECT_EQ(x.alpha_mode, y.alpha_mode);
    EXPECT_EQ(x.alpha_cutoff, y.alpha_cutoff);
    EXPECT_EQ(x.double_sided, y.double_sided);
    expect_same_texture(x.base_color, y.base_color);
    expect_same_texture(x.metallic_roughness, y.metallic_roughness);
    expect_same_texture(x.normal, y.normal);
    expect_same_texture(x.occlusion, y.occlusion);
    expect_same_texture(x.emissive, y.emissive);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    EXPECT_EQ(a.images[i].width, b.images[i].width);
    EXPECT_EQ(a.images[i].height, b.images[i].height);
    EXPECT_EQ(a.images[i].srgb, b.images[i].srgb);
    EXPECT_TRUE(a.images[i].rgba8 == b.images[i].rgba8) << "image " << i << " pixels differ";
  }
  ASSERT_EQ(a.lights.size(), b.lights.size());
  for (size_t t : {0u, 1u}) {
    const float time = float(t) * 1.3f;
    const SceneInstant x = a.evaluate(time), y = b.evaluate(time);
    ASSERT_EQ(x.draws.size(), y.draws.size());
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(x.bounds_min[k], y.bounds_min[k], 1e-4f);
      EXPECT_NEAR(x.bounds_max[k], y.bounds_max[k], 1e-4f);
    }
    for (size_t d = 0; d < x.draws.size(); ++d) {
      EXPECT_EQ(x.draws[d].mesh, y.draws[d].mesh);
      EXPECT_EQ(x.draws[d].primitive, y.draws[d].primitive);
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(x.draws[d].world_min[k], y.draws[d].world_min[k], 1e-4f);
        EXPECT_NEAR(x.draws[d].world_max[k], y.draws[d].world_max[k], 1e-4f);
      }
    }
    ASSERT_EQ(x.lights.size(), y.lights.size());
    for (size_t l = 0; l < x.lights.size(); ++l) {
      EXPECT_EQ(x.lights[l].light.type, y.lights[l].light.type);
      EXPECT_EQ(x.lights[l].light.color, y.lights[l].light.color);
      EXPECT_EQ(x.lights[l].light.intensity, y.lights[l].light.intensity);
      EXPECT_EQ(x.lights[l].light.range, y.lights[l].light.range);
      EXPECT_EQ(x.lights[l].light.outer_cone_rad, y.lights[l].light.outer_cone_rad);
      EXPECT_NEAR(glm::distance(x.lights[l].position, y.lights[l].position), 0.0f, 1e-4f);
      EXPECT_NEAR(glm::distance(x.lights[l].direction, y.lights[l].direction), 0.0f, 1e-4f);
    }
    ASSERT_EQ(x.cameras.size(), y.cameras.size());
  }
}

TEST(Export, DefaultSceneRoundTrips) {
  const Scene original = make_default_scene();
  const std::string path = test::tmp_dir("scene_export") + "/default.glb";
  export_glb(original, path);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const Scene back = load_gltf(path);
  EXPECT_EQ(back.name, "default");
  expect_same_scene(original, back);
  // Geometry itself is carried bit for bit.
  ASSERT_EQ(original.meshes.size(), back.meshes.size());
  for (size_t m = 0; m < original.meshes.size(); ++m)
    for (size_t p = 0; p < original.meshes[m].primitives.size(); ++p) {
      const Primitive &x = original.meshes[m].primitives[p], &y = back.meshes[m].primitives[p];
      EXPECT_TRUE(x.positions == y.positions && x.indices == y.indices && x.normals == y.normals &&
                  x.tangents == y.tangents && x.uv0 == y.uv0)
          << original.meshes[m].name;
    }
  // Exporting the reloaded scene gives the same file content again: the binary chunk (geometry, images)
  // byte for byte, the JSON equal except node rotations, which the loader renormalises (a unit quaternion
  // may move by up to two float ulps, so these are compared to 2.5e-7).
  const std::string again = test::tmp_dir("scene_export") + "/default_again.glb";
  export_glb(back, again);
  const std::string first = file_bytes(path), second = file_bytes(again);
  auto chunks = [](const std::string& glb) {
    uint32_t json_len = 0;
    std::memcpy(&json_len, glb.data() + 12, 4);
    return std::pair{json::parse(glb.substr(20, json_len)), glb.substr(20 + json_len)};
  };
  ASSERT_GT(first.size(), 20u);
  ASSERT_GT(second.size(), 20u);
  auto [j1, bin1] = chunks(first);
  auto [j2, bin2] = chunks(second);
  EXPECT_TRUE(bin1 == bin2) << "the binary chunk changed";
  ASSERT_EQ(j1["nodes"].size(), j2["nodes"].size());
  for (size_t i = 0; i < j1["nodes"].size(); ++i) {
    json& a = j1["nodes"][i];
    json& b = j2["nodes"][i];
    ASSERT_EQ(a.contains("rotation"), b.contains("rotation")) << i;
    if (a.contains("rotation")) {
      for (int k = 0; k < 4; ++k) EXPECT_NEAR(a["rotation"][k].get<double>(), b["rotation"][k].get<double>(), 2.5e-7) << i;
      a.erase("rotation");
      b.erase("rotation");
    }
  }
  EXPECT_EQ(j1.dump(), j2.dump());
}

TEST(Export, RealScenesRoundTrip) {
  std::string missing;
  for (const char* rel : {"SimpleInstancing/glTF/SimpleInstancing.gltf", "BoxTextured/glTF/BoxTextured.gltf",
                          "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb"}) {
    const std::string src = test::scene_path(rel);
    if (!fs::exists(src)) {
      missing += std::string(missing.empty() ? "" : ", ") + rel;
      continue;
    }
    SCOPED_TRACE(rel);
    const Scene a = load_gltf(src);
    const std::string path = test::tmp_dir("scene_export") + "/" + fs::path(src).stem().string() + ".glb";
    export_glb(a, path);
    expect_same_scene(a, load_gltf(path));
  }
  // The scenes found were checked above; the skip makes the missing ones visible.
  if (!missing.empty()) GTEST_SKIP() << "scenes not found, not round-tripped: " << missing;
}

TEST(Export, UnwritablePathIsAnInputError) {
  const std::string path = test::tmp_dir("scene_export") + "/no_such_dir/x.glb";
  try {
    export_glb(make_default_scene(), path);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(path + ": ", 0), 0u) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace tessera
