// Host time of whole frames and of each pass, and Mpixels/s, for the workloads on real scenes at
// 1920x1080 (scenes from TESSERA_SCENES_DIR; the default scene is always there).
//   tessera_bench --benchmark_filter=forward/MetalRough
// Each benchmark reports the mean host milliseconds of every pass as a counter (ms_<pass>).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>

#include "arch/config.h"
#include "arch/model.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/post.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

struct Loaded {
  Scene scene;
  bool ok = false;
};

const Loaded& scene_named(const std::string& name) {
  static std::map<std::string, Loaded> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  Loaded l;
  const std::string dir = TESSERA_SCENES_DIR;
  static const std::map<std::string, std::string> files = {
      {"DamagedHelmet", "DamagedHelmet/glTF-Binary/DamagedHelmet.glb"},
      {"MetalRoughSpheresNoTextures", "MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"},
  };
  if (name == "default") {
    l.scene = make_default_scene();
    l.ok = true;
  } else if (std::filesystem::exists(dir + "/" + files.at(name))) {
    l.scene = load_gltf(dir + "/" + files.at(name));
    l.ok = true;
  }
  return cache.emplace(name, std::move(l)).first->second;
}

// `arch`: empty for the functional run alone, else a preset whose model observes the frame (its host
// overhead is the difference; its figures are reported as counters). `cli_camera`: the camera of
// bench/cli_speed.sh's helmet job (eye 0,0,2.2, fovy 45) instead of the scene's framing, so a
// `tessera run` frame compares like for like.
void frame(benchmark::State& state, const std::string& workload, const std::string& scene_name, int lights,
           const std::string& arch = "", const std::map<std::string, std::string>& set = {}, bool cli_camera = false) {
  const Loaded& l = scene_named(scene_name);
  if (!l.ok) {
    state.SkipWithError(("scene not found under " + std::string(TESSERA_SCENES_DIR)).c_str());
    return;
  }
  Device dev;
  std::unique_ptr<ArchModel> model;
  if (!arch.empty()) {
    model = make_arch_model(load_arch(arch));
    model->attach_device(&dev);
    dev.set_observer(model.get());
  }
  auto w = make_workload(workload);
  w->configure(resolve_options(*w, set));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(dev, l.scene);
  ViewRequest view;
  view.width = 1920;
  view.height = 1080;
  view.generated_lights = lights;
  if (cli_camera) {
    // As the CLI fills them for --eye without --target/--up.
    view.eye = glm::vec3(0.0f, 0.0f, 2.2f), view.target = glm::vec3(0.0f), view.up = glm::vec3(0.0f, 1.0f, 0.0f);
    view.fovy_deg = 45.0f;
  }
  const SceneInstant first = l.scene.evaluate(0.0f);
  const FrameInput in = make_frame_input(l.scene, first, view, 0, 0.0f);
  std::map<std::string, double> pass_ms;
  int frame_index = 0;
  for (auto _ : state) {
    dev.clear_passes();
    if (model) model->begin_frame(frame_index++);
    FrameOutput out = renderer.render(dev, in);
    for (const PassRecord& p : dev.passes()) pass_ms[p.name] += p.host_ms;
    dev.destroy(out.hdr);
    dev.destroy(out.display);
  }
  for (const auto& [name, ms] : pass_ms) state.counters["ms_" + name] = ms / double(state.iterations());
  if (model) {
    state.counters["dram_MB"] = double(model->frame().dram_total_bytes()) / 1e6;
    state.counters["sim_cycles"] = model->frame().cycles;
  }
  state.counters["Mpixels/s"] = benchmark::Counter(1920.0 * 1080.0 / 1e6, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK_CAPTURE(frame, forward/DamagedHelmet/64, std::string("forward"), std::string("DamagedHelmet"), 64)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, forward/MetalRough/64, std::string("forward"), std::string("MetalRoughSpheresNoTextures"), 64)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, forward/default/0, std::string("forward"), std::string("default"), 0)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
// The architecture models' host overhead (fast fidelity) against the functional frames above.
BENCHMARK_CAPTURE(frame, forward_arch/DamagedHelmet/desktop-imr, std::string("forward"), std::string("DamagedHelmet"), 64, std::string("desktop-imr"))
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, forward_arch/DamagedHelmet/mali-g710-like, std::string("forward"), std::string("DamagedHelmet"), 64, std::string("mali-g710-like"))
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, forward_arch/default/desktop-imr, std::string("forward"), std::string("default"), 0, std::string("desktop-imr"))
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, forward_arch/default/mali-g710-like, std::string("forward"), std::string("default"), 0, std::string("mali-g710-like"))
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// The lighting workloads at 64 lights (issue 4's host-time target: deferred within 2x of
// `glref --mode time --lights 64` on the same scene and camera).
using Options = std::map<std::string, std::string>;
BENCHMARK_CAPTURE(frame, deferred/DamagedHelmet/64, std::string("deferred"), std::string("DamagedHelmet"), 64)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, deferred/default/64, std::string("deferred"), std::string("default"), 64)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, deferred_volumes/DamagedHelmet/64, std::string("deferred"), std::string("DamagedHelmet"), 64,
                  std::string(), Options{{"lighting", "volumes"}})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, deferred_subpass/DamagedHelmet/64, std::string("deferred"), std::string("DamagedHelmet"), 64,
                  std::string(), Options{{"merge", "subpass"}})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
// `tessera run --workload deferred --lights 64 --eye 0,0,2.2 --fovy 45 --width 1920 --height 1080`'s frame
// (desktop-imr is the CLI's default architecture): the functional frame alone and with the model.
BENCHMARK_CAPTURE(frame, deferred_cli/DamagedHelmet/64, std::string("deferred"), std::string("DamagedHelmet"), 64,
                  std::string(), Options{}, true)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(frame, deferred_cli/DamagedHelmet/desktop-imr, std::string("deferred"), std::string("DamagedHelmet"), 64,
                  std::string("desktop-imr"), Options{}, true)
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

namespace {

// The rasterizer's own cost per pixel: one full-screen triangle at 1080p with a shader that only writes
// a constant, to an RGBA8 target.
class ConstantFS final : public FragmentShader {
 public:
  const char* name() const override { return "bench.constant"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(0.25f, 0.5f, 0.75f, 1.0f);
  }
};

void fullscreen_constant(benchmark::State& state) {
  static const ConstantFS fs;
  Device dev;
  TextureDesc d;
  d.name = "target";
  d.format = Format::RGBA8;
  d.width = 1920;
  d.height = 1080;
  ResourceId t = dev.create_texture(d);
  for (auto _ : state) {
    dev.clear_passes();
    RenderPassDesc rp;
    rp.name = "fullscreen";
    rp.kind = PassKind::Fullscreen;
    AttachmentDesc a;
    a.name = "target";
    a.texture = t;
    a.load = LoadOp::DontCare;
    rp.attachments = {a};
    dev.begin_render_pass(rp);
    draw_fullscreen(dev, &fs, Bindings{}, "constant");
    dev.end_render_pass();
  }
  state.counters["Mpixels/s"] = benchmark::Counter(1920.0 * 1080.0 / 1e6, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK(fullscreen_constant)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

BENCHMARK_MAIN();
