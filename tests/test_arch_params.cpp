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

// The preset on which a parameter matters (its model kind and the components it configures).
std::string preset_for(const std::string& key) {
  if (key.rfind("gmem.", 0) == 0 || key == "tile.per_core" || key == "hsr.lrz_block_px") return "adreno-740-like";
  if (key.rfind("cache.rop", 0) == 0 || key == "cache.colour_bytes" || key == "cache.depth_bytes" || key.rfind("zs.hiz", 0) == 0 ||
      key == "compression.fast_clear" || key == "core.work_block_px")
    return "desktop-imr";
  if (key == "geometry.mode") return "apple-like";
  return "mali-g710-like";
}

// A different valid value: doubled or halved within the range, a bool flipped, another choice; a few
// parameters get the value where they act on these frames.
std::string variant(const ParamSpec& p, const ArchConfig& base) {
  static const std::map<std::string, std::string> chosen = {
      {"core.work_block_px", "16"},         // 32 -> 16: smaller cache domains
      {"tile.width_px", "16"},              // Panfrost's largest tile, below the 32 the budget allows
      {"tile.height_px", "16"},
      {"geometry.parameter_buffer_bytes", "65536"},  // the smallest: the frames overflow it
      {"tile.sizing", "\"fixed\""},
      {"model.kind", "\"imr\""},
      {"hsr.mode", "\"none\""},
      {"geometry.mode", "\"idvs\""},
      {"compression.colour", "\"none\""},
      {"compression.depth", "\"ubwc\""},
      {"hsr.fpk_queue_depth", "1"},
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

ArchConfig with(const std::string& preset, const std::string& key, const std::string& value) {
  const size_t dot = key.find('.');
  return load_arch_text("[preset]\ninherits = \"" + preset + "\"\ndescription = \"variant\"\n[" + key.substr(0, dot) + "]\n" +
                            key.substr(dot + 1) + " = " + value + "\n",
                        "variant.toml");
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
      {"geometry.vertex_cache_entries", "not modelled yet: the functional pipeline counts a 32-entry FIFO (issue 14, left)"},
  };
  std::vector<ArchConfig> cfgs;
  std::vector<std::string> keys;
  std::set<std::string> bases;
  for (const ParamSpec& p : arch_params()) bases.insert(preset_for(p.key));
  for (const std::string& b : bases) cfgs.push_back(load_arch(b)), keys.push_back("base:" + b);
  for (const ParamSpec& p : arch_params()) {
    if (not_moving.count(p.key)) continue;
    const std::string preset = preset_for(p.key);
    cfgs.push_back(with(preset, p.key, variant(p, load_arch(preset))));
    keys.push_back(p.key);
  }
  const std::vector<nlohmann::json> costs = cost_all(cfgs);
  std::map<std::string, const nlohmann::json*> base_cost;
  for (size_t i = 0; i < keys.size(); ++i)
    if (keys[i].rfind("base:", 0) == 0) base_cost[keys[i].substr(5)] = &costs[i];
  for (size_t i = 0; i < keys.size(); ++i) {
    if (keys[i].rfind("base:", 0) == 0) continue;
    const nlohmann::json& b = *base_cost.at(preset_for(keys[i]));
    EXPECT_NE(costs[i].dump(), b.dump()) << keys[i] << " = " << variant(*find_param(keys[i]), load_arch(preset_for(keys[i])))
                                         << " on " << preset_for(keys[i]) << " changed no figure";
  }
}
