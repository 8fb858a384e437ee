// Every declared architecture parameter is read: for each one, a model with that parameter changed
// (and nothing else) costs the same frames as its preset, and some figure of its stats must differ.
// One functional render feeds every variant at once (an ObserverFanOut), so the check is cheap. The
// parameters that are not expected to move a figure on these frames are listed with the reason.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "arch/model.h"
#include "sim/device.h"
#include "sim/observers.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

// The preset on which a parameter matters (its model kind and the components it configures), and the
// fidelity: parameters of the set-associative caches act in the detailed one only (fast estimates from
// capacities).
struct Base {
  std::string preset, fidelity = "fast";
  std::string table, lines;  // extra lines of one table: e.g. associativity only matters once the cache is small
  std::string id() const { return preset + "/" + fidelity + (lines.empty() ? "" : "/" + table + ":" + lines); }
};
Base base_for(const std::string& key) {
  Base b;
  b.preset = "mali-g710-like";
  if (key.rfind("gmem.", 0) == 0 || key == "tile.per_core" || key == "hsr.lrz_block_px") b.preset = "adreno-740-like";
  if (key.rfind("cache.rop", 0) == 0 || key == "cache.colour_bytes" || key == "cache.depth_bytes" || key.rfind("zs.hiz", 0) == 0 ||
      key == "compression.fast_clear" || key == "core.work_block_px")
    b.preset = "desktop-imr";
  if (key == "geometry.mode") b.preset = "apple-like";
  if (key == "tile.sizing") b.preset = "adreno-740-like";
  if (key == "cache.l2_ways") b.table = "cache", b.lines = "l2_bytes = 65536\n";
  if (key == "cache.rop_ways") b.table = "cache", b.lines = "colour_bytes = 2048\ndepth_bytes = 2048\n";
  // The CCUs take GMEM in the FULL layout only through the VPC attribute buffer (A750 class).
  if (key == "gmem.ccu_count") b.table = "gmem", b.lines = "vpc_attr_buf_bytes = 131072\n";
  // The visibility stream needs a binning pass: more than 2 bins (3 x 3 of at most 128 x 64 px).
  if (key == "gmem.vsc_pipes") b.table = "gmem", b.lines = "tile_max_w_px = 128\ntile_max_h_px = 64\n";
  if (key.rfind("cache.rop", 0) == 0 || key == "cache.colour_bytes" || key == "cache.depth_bytes" || key == "cache.texture_ways" ||
      key == "cache.l2_ways" || key == "tile.order")
    b.fidelity = "detailed";
  if (key.rfind("model.sampling_", 0) == 0) b.fidelity = "sampled";  // read by the sampled fidelity only
  if (key == "model.draw_sampling_rate") b.preset = "desktop-imr", b.fidelity = "sampled";  // IMR render targets, sampled only
  return b;
}

// A different valid value: doubled or halved within the range, a bool flipped, another choice; a few
// parameters get the value where they act on these frames.
std::string variant(const ParamSpec& p, const ArchConfig& base) {
  static const std::map<std::string, std::string> chosen = {
      {"core.work_block_px", "16"},         // 32 -> 16: smaller cache domains
      {"tile.width_px", "16"},              // Panfrost's largest tile, below the 32 the budget allows
      {"tile.height_px", "16"},
      {"geometry.parameter_buffer_bytes", "65536"},  // the smallest: the frames overflow it
      {"tile.sizing", "\"fixed\""},        // adreno-740-like: one 1024x1008 tile instead of turnip's 384x192 bin
      {"gmem.tile_align_w_px", "32"},       // 320 px wide bins instead of 384
      {"gmem.tile_align_h_px", "4"},        // 180 px high bins instead of 192
      {"gmem.tile_max_w_px", "128"},        // several bins instead of one
      {"gmem.tile_max_h_px", "64"},
      {"cache.l2_bytes", "32768"},          // the frames' textures no longer fit
      {"cache.l2_ways", "1"},               // direct mapped: conflict misses
      {"cache.texture_ways", "1"},
      {"cache.colour_bytes", "1024"},       // small ROP caches: re-touches miss
      {"cache.depth_bytes", "1024"},
      {"cache.rop_partitions", "1"},
      {"cache.rop_ways", "1"},
      {"model.kind", "\"tbdr\""},           // mode "tbdr" in every pass
      {"hsr.mode", "\"none\""},
      {"geometry.mode", "\"idvs\""},
      {"compression.colour", "\"none\""},
      {"compression.depth", "\"ubwc\""},
      {"hsr.fpk_queue_depth", "1"},
      {"gmem.vsc_pipes", "1"},              // one pipe for all bins: wider bitfields in the stream
      {"core.max_threads", "1024"},         // doubling either capacity leaves the other the limit: halve them
      {"core.register_file_bytes", "131072"},
      {"model.draw_sampling_rate", "0.25"},  // 0 (every draw) -> a quarter of each stratum's draws
  };
  if (auto it = chosen.find(p.key); it != chosen.end()) return it->second;
  const ParamValue& v = base.values.at(p.key);
  switch (p.type) {
    case ParamType::Int: {
      const int64_t x = std::get<int64_t>(v);
      const int64_t up = x == 0 ? 1 : x * 2;
      return std::to_string(double(up) <= p.max ? up : std::max<int64_t>(int64_t(p.min), x / 2));
    }
    case ParamType::Float: {
      const double x = std::get<double>(v);
      const double up = x == 0 ? 1.0 : x * 2;
      return std::to_string(up <= p.max ? up : std::max(p.min, x / 2));
    }
    case ParamType::Bool: return std::get<bool>(v) ? "false" : "true";
    case ParamType::Choice:
      for (const std::string& c : p.choices)
        if (c != std::get<std::string>(v)) return "\"" + c + "\"";
  }
  return "";
}

ArchConfig with(const Base& b, const std::string& key = "", const std::string& value = "") {
  std::string text = "[preset]\ninherits = \"" + b.preset + "\"\ndescription = \"variant\"\n";
  std::map<std::string, std::string> tables;
  if (key != "model.fidelity") tables["model"] += "fidelity = \"" + b.fidelity + "\"\n";
  if (!b.lines.empty()) tables[b.table] += b.lines;
  if (!key.empty()) {
    const size_t dot = key.find('.');
    tables[key.substr(0, dot)] += key.substr(dot + 1) + " = " + value + "\n";
  }
  for (const auto& [t, body] : tables) text += "[" + t + "]\n" + body;
  return load_arch_text(text, "variant.toml");
}

// Two frames (so transaction elimination has a previous frame) of the default scene with deferred
// shading and SSAO (render passes, MSAA-free G-buffer, compute passes, textures, buffers), every model
// attached at once; each model's stats of both frames as one JSON.
std::vector<nlohmann::json> cost_all(const std::vector<ArchConfig>& cfgs) {
  static const Scene scene = make_default_scene();
  Device dev;
  std::vector<std::unique_ptr<ArchModel>> models;
  ObserverFanOut fan;
  for (const ArchConfig& c : cfgs) {
    models.push_back(make_arch_model(c));
    models.back()->attach_device(&dev);
    fan.add(models.back().get());
  }
  auto w = make_workload("deferred");
  w->configure(resolve_options(*w, {}));
  FrameRenderer renderer(*w, make_effects("ssao"));
  renderer.prepare(dev, scene);
  ViewRequest view;
  view.width = 320;
  view.height = 180;
  dev.set_observer(&fan);
  std::vector<nlohmann::json> out(models.size());
  for (int f = 0; f < 2; ++f) {
    const FrameInput in = make_frame_input(scene, scene.evaluate(0.0f), view, f, 0.0f);
    for (auto& m : models) m->begin_frame(f);
    renderer.render(dev, in);
    for (size_t i = 0; i < models.size(); ++i) {
      for (const PassCost& p : models[i]->pass_costs()) out[i][std::to_string(f)][p.name] = p.to_json();
      out[i][std::to_string(f)]["frame"] = models[i]->frame().to_json();
    }
  }
  dev.set_observer(nullptr);
  return out;
}

}  // namespace

TEST(ArchParams, EveryDeclaredParameterMovesSomeFigure) {
  // Not expected to change these frames, and why.
  const std::map<std::string, std::string> not_moving = {
      {"hsr.fpk_kill_fraction", "deprecated: replaced by hsr.fpk_queue_depth, accepted and ignored"},
      {"model.default_fs_alu_ops", "fallback when a draw event carries no shader cost (the device always sends one)"},
      {"model.default_per_light_alu_ops", "fallback when a draw event carries no shader cost"},
      {"model.default_vs_alu_ops", "fallback when a draw event carries no shader cost"},
      {"model.default_vertex_input_bytes", "fallback when a draw event carries no vertex layout"},
      {"model.default_varying_floats", "fallback when a draw event carries no vertex shader"},
      {"model.default_cs_alu_ops", "fallback without dispatch events (test_compute_cost covers it)"},
      {"model.sampling_seed", "draws other tiles, which moves a figure only where the fast and detailed texture caches disagree tile by tile (not on these frames; test_model_sampling covers it on DamagedHelmet)"},
      {"gmem.ccu_reserved_fraction", "acts on turnip's AVOID_CCU layout only (an MSAA resolve the blit path cannot take; sizer tests cover it)"},
  };
  std::vector<ArchConfig> cfgs;
  std::vector<std::string> keys;
  std::map<std::string, Base> bases;
  for (const ParamSpec& p : arch_params()) bases[base_for(p.key).id()] = base_for(p.key);
  for (const auto& [id, b] : bases) cfgs.push_back(with(b)), keys.push_back("base:" + id);
  std::map<std::string, std::string> values;
  for (const ParamSpec& p : arch_params()) {
    if (not_moving.count(p.key)) continue;
    const Base b = base_for(p.key);
    values[p.key] = variant(p, with(b));
    cfgs.push_back(with(b, p.key, values[p.key]));
    keys.push_back(p.key);
  }
  const std::vector<nlohmann::json> costs = cost_all(cfgs);
  std::map<std::string, const nlohmann::json*> base_cost;
  for (size_t i = 0; i < keys.size(); ++i)
    if (keys[i].rfind("base:", 0) == 0) base_cost[keys[i].substr(5)] = &costs[i];
  for (size_t i = 0; i < keys.size(); ++i) {
    if (keys[i].rfind("base:", 0) == 0) continue;
    const Base b = base_for(keys[i]);
    EXPECT_NE(costs[i].dump(), base_cost.at(b.id())->dump()) << keys[i] << " = " << values[keys[i]] << " on " << b.id() << " changed no figure";
  }
}
