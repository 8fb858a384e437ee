#include "run_report.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <functional>
#include <type_traits>

#include "analysis/charts.h"
#include "analysis/compare.h"
#include "analysis/report.h"
#include "analysis/texture_exr.h"
#include "sim/common.h"
#include "sim/format.h"
#include "traces/events.h"

namespace tessera {

nlohmann::json effects_json(const std::vector<std::pair<std::string, std::map<std::string, std::string>>>& effects) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& [name, options] : effects) a.push_back({{"name", name}, {"options", options}});
  return a;
}

namespace {
// A finished output file again under another name (a capture equal to an earlier one).
void copy_file(const std::string& from, const std::string& to) {
  std::error_code ec;
  std::filesystem::copy_file(from, to, std::filesystem::copy_options::overwrite_existing, ec);
  if (ec) throw InputError("cannot write EXR '" + to + "': " + ec.message());
}

// tiles.json: per pass of the last frame, the cost model's cycles per tile and the primitives binned per
// tile, each with its own grid (they differ when the binning tile is not the cost tile).
nlohmann::json tiles_json(const std::string& arch, uint32_t width, uint32_t height, const std::vector<PassCost>& costs) {
  nlohmann::json passes = nlohmann::json::array();
  for (const PassCost& c : costs) {
    nlohmann::json p = {{"name", c.name}, {"render_mode", c.mode}};
    const size_t n = size_t(c.cost_tiles_x) * c.cost_tiles_y;
    if (n && c.cycles_per_tile.size() == n) {
      nlohmann::json v = nlohmann::json::array();
      for (double x : c.cycles_per_tile) v.push_back(uint64_t(std::llround(x)));
      p["cycles_per_tile"] = {{"tile_width_px", c.cost_tile_w}, {"tile_height_px", c.cost_tile_h},
                              {"tiles_x", c.cost_tiles_x}, {"tiles_y", c.cost_tiles_y}, {"values", v}};
    }
    if (!c.primitives_per_tile.empty() && c.onchip.tile_width && c.onchip.tile_height)
      p["primitives_per_tile"] = {{"tile_width_px", c.onchip.tile_width}, {"tile_height_px", c.onchip.tile_height},
                                  {"tiles_x", c.tiles_x}, {"tiles_y", c.tiles_y}, {"values", c.primitives_per_tile}};
    if (p.size() > 2) passes.push_back(std::move(p));
  }
  return {{"tessera_version", kVersion}, {"arch", arch}, {"width", width}, {"height", height}, {"passes", passes}};
}
}  // namespace

// Captures every attachment each pass wrote, at its format's precision, while the textures still exist:
// the stored bits are copied (rows in parallel) and converted to EXR channels only when written, on the
// write phase's parallel tasks. A capture whose bits equal an earlier one of the same texture view (a
// depth buffer the next pass only tests against) shares that copy, and its file is a copy of that file.
//
// Each distinct copy's file is encoded as soon as it is copied, on a low-priority arena, so its encode
// fills the cores the rest of the frame leaves idle (the models' serial end-of-pass work, the frame's
// JSON) instead of waiting for the write phase; the write phase's other files join that arena and
// wait for all of it. Only when the files are made changes: each is made from its own copy.
class RunReport::Capture final : public PipelineObserver {
 public:
  Capture(Device& dev, OutputDir& out) : dev_(dev), out_(out) {}
  ~Capture() noexcept override {
    // A run that failed mid-way lets the encodes finish before their copies go (errors dropped: the
    // run's own error is the one reported).
    try {
      wait();
    } catch (...) {
    }
  }
  bool enabled = false;
  struct Image {
    std::string name;  // <pass>.<attachment or storage texture>
    std::shared_ptr<const TexelCopy> texels;
    ExrPixel type;
    ResourceId texture;
    uint32_t level, layer;
    std::string path;  // targets/<name>.exr in the staging folder
    bool encoded = false;  // this image's copy is encoded to `path` (the first capture of that copy)
  };
  std::vector<Image> images;
  // Runs f on the encode arena (with the captures' encodes).
  void run(std::function<void()> f) {
    arena_.execute([&] { group_.run(std::move(f)); });
  }
  // Waits for everything run() and the captures started, helping on this thread; rethrows the first error.
  void wait() {
    arena_.execute([&] { group_.wait(); });
  }
  double ms = 0.0;  // spent copying targets out, for host_ms.capture_targets
  void end_pass(const PassRecord& p) override {
    if (!enabled) return;
    const auto t0 = std::chrono::steady_clock::now();
    struct Add {
      const std::chrono::steady_clock::time_point t0;
      double& ms;
      ~Add() { ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(); }
    } add{t0, ms};
    for (size_t i = 0; i < p.attachments.size(); ++i) {
      const AttachmentDesc& a = p.attachments[i];
      keep(p.name + "." + a.name, a.texture, a.level, a.layer);
    }
    // What compute passes stored (AO, mip chains): level 0, layer 0.
    for (ResourceId id : p.storage_textures) keep(p.name + "." + dev_.texture(id).desc().name, id, 0, 0);
  }
  static ExrPixel pixel_type(Format f) {
    switch (f) {
      case Format::R32F: case Format::RG32F: case Format::RGBA32F: case Format::D32F: case Format::D24S8: case Format::D16:
        return ExrPixel::Float;
      default: return ExrPixel::Half;
    }
  }

 private:
  void keep(std::string name, ResourceId id, uint32_t level, uint32_t layer) {
    const Texture& t = dev_.texture(id);
    std::shared_ptr<const TexelCopy> texels;
    for (const Image& e : images)
      if (e.texture == id && e.level == level && e.layer == layer && same_texels(*e.texels, t, level, layer)) {
        texels = e.texels;  // unchanged since that pass: no second copy
        break;
      }
    const bool fresh = !texels;
    if (fresh) texels = std::make_shared<const TexelCopy>(copy_texels(t, level, layer));
    std::string path = out_.file("targets/" + name + ".exr");
    images.push_back({std::move(name), texels, pixel_type(t.format()), id, level, layer, path, fresh});
    if (fresh) run([texels, type = images.back().type, path] { write_texels_exr(path, *texels, type); });
  }
  Device& dev_;
  OutputDir& out_;
  tbb::task_arena arena_{tbb::task_arena::automatic, 1, tbb::task_arena::priority::low};
  tbb::task_group group_;
};

// An architecture model's pass-boundary work (begin_pass, and end_pass: the serial end-of-pass costing,
// e.g. the L2 reuse pass over the tiles' misses) runs after the device has timed the pass, so it is in no
// pass's host_ms. This wrapper times it for stats.json's host_ms.model_pass_ends; the per-tile texel
// sinks go straight to the model (they run inside the passes and are in their host_ms).
class RunReport::TimedModel final : public PipelineObserver {
 public:
  explicit TimedModel(PipelineObserver* m, double* ms) : m_(m), ms_(ms) {}
  void begin_pass(const RenderPassDesc& d) override { timed([&] { m_->begin_pass(d); }); }
  void on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds, size_t count) override {
    m_->on_primitives(draw, primitive, bounds, count);
  }
  TexelSink* texel_sink(uint32_t tile) override { return m_->texel_sink(tile); }
  void on_tile(uint32_t index, const ScreenTile& tile, uint32_t primitives, const Counters& c) override {
    m_->on_tile(index, tile, primitives, c);
  }
  void end_pass(const PassRecord& r) override { timed([&] { m_->end_pass(r); }); }
  void on_draw(const DrawCommand& cmd) override { m_->on_draw(cmd); }
  void on_next_subpass() override { m_->on_next_subpass(); }
  void on_dispatch(const DispatchCommand& cmd) override { m_->on_dispatch(cmd); }

 private:
  template <class F>
  void timed(F&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    *ms_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  PipelineObserver* m_;
  double* ms_;
};

RunReport::RunReport(Device& dev, OutputDir& out, const RunInfo& info)
    : dev_(dev), out_(out), info_(info), capture_(std::make_unique<Capture>(dev, out)) {
  fanout_.add(capture_.get());
  fanout_.add(&buffer_lines_);
  dev_.set_observer(&fanout_);
}

void RunReport::add_architecture(const ArchConfig& arch) {
  Arch a;
  a.model = make_arch_model(arch);
  a.model->attach_device(&dev_);
  a.model->attach_fast_inputs(fast_inputs_);
  a.model->share_buffer_lines(&buffer_lines_);
  a.config = arch.to_json();
  timed_models_.push_back(std::make_unique<TimedModel>(a.model.get(), &model_pass_end_ms_));
  fanout_.add(timed_models_.back().get());
  archs_.push_back(std::move(a));
}

RunReport::~RunReport() {
  // A run that failed mid-way still lets its encodes finish before their buffers go (errors dropped: the
  // run's own error is the one reported).
  for (tbb::task_group& g : frame_png_jobs_) {
    try {
      g.wait();
    } catch (...) {
    }
  }
  dev_.set_observer(nullptr);
}

void RunReport::wait_frame_pngs() {
  for (tbb::task_group& g : frame_png_jobs_) g.wait();
}

void RunReport::set_event_recorder(trace::EventRecorder* r) {
  events_ = r;
  fanout_.add(r);
  set_fast_inputs(&r->fast_inputs());
}

void RunReport::set_fast_inputs(FastInputs* f) {
  fast_inputs_ = f;
  for (Arch& a : archs_) a.model->attach_fast_inputs(f);
}

void RunReport::begin_frame(int frame) {
  if (events_) events_->begin_frame(frame);
  capture_->enabled = images_ && !info_.minimal_outputs && frame == info_.frames - 1;
  dev_.clear_passes();
  for (Arch& a : archs_) a.model->begin_frame(frame);
}

void RunReport::end_frame(int frame, float time_s, const FrameOutput& fo, const CameraParams& cam) {
  auto v3 = [](const glm::vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
  camera_json_ = {{"eye", v3(cam.eye)}, {"target", v3(cam.target)}, {"up", v3(cam.up)},
                  {"fovy_deg", cam.fovy_deg}, {"near", cam.znear}, {"far", cam.zfar}};
  nlohmann::json passes = nlohmann::json::array();
  for (const PassRecord& p : dev_.passes()) passes.push_back(pass_json(p));
  // What each pass read and wrote in the frame's graph, with the resource versions (docs/frame.md).
  auto uses_json = [](const std::vector<RenderGraph::Use>& uses) {
    nlohmann::json a = nlohmann::json::array();
    for (const RenderGraph::Use& u : uses) {
      nlohmann::json j = {{"name", u.resource}, {"version", u.version}};
      if (u.view.level) j["level"] = u.view.level;
      if (u.view.layer) j["layer"] = u.view.layer;
      a.push_back(j);
    }
    return a;
  };
  for (const RenderGraph::PassUses& u : fo.uses)
    for (auto& pj : passes)
      if (pj["name"] == u.pass) {
        pj["reads"] = uses_json(u.reads);
        pj["writes"] = uses_json(u.writes);
      }
  // Each effect's error against its ground truth goes to its final pass.
  for (const EffectReference& r : fo.references)
    for (auto& pj : passes)
      if (pj["name"] == r.pass) pj["error_vs_reference"] = r.error;
  const nlohmann::json fj = frame_json(dev_.passes());
  const nlohmann::json culled = culled_json(fo.culled);
  if (events_)
    events_->end_frame(frame, {{"time_s", time_s}, {"camera", camera_json_}, {"passes", passes}, {"frame", fj}, {"culled", culled}});
  cost_frame(frame, time_s, passes, fj, culled);
  const Texture& disp = dev_.texture(fo.display);
  TESSERA_CHECK(disp.format() == Format::RGBA8_SRGB && disp.texel_bytes() == 4, "display image is RGBA8_SRGB");
  if (info_.frames > 1) {
    char name[64];
    std::snprintf(name, sizeof name, "frames/%04d.png", frame);
    const size_t k = size_t(frame) % 2;
    frame_png_jobs_[k].wait();  // the encode of two frames ago is done with this buffer
    std::vector<uint8_t>& px = frame_png_[k];
    px.resize(size_t(disp.width()) * disp.height() * 4);
    std::memcpy(px.data(), disp.data(0), px.size());
    frame_png_jobs_[k].run([&px, w = disp.width(), h = disp.height(), path = out_.file(name)] { write_png(path, w, h, px.data()); });
  }
  if (frame == info_.frames - 1) {
    last_records_ = dev_.passes();
    last_out_ = fo;
  } else {
    dev_.destroy(fo.hdr);
    dev_.destroy(fo.display);
  }
}

void RunReport::end_frame_recorded(int frame, const nlohmann::json& f, const CostSnapshot* costs) {
  try {
    camera_json_ = f.at("camera");
    cost_frame(frame, f.at("time_s").get<float>(), f.at("passes"), f.at("frame"), f.at("culled"), costs);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(std::string("recorded frame stats: missing or mistyped field (") + e.what() + ")");
  }
}

RunReport::CostSnapshot RunReport::snapshot_costs() const {
  CostSnapshot s;
  for (const Arch& a : archs_) {
    s.passes.push_back(a.model->pass_costs());
    s.frame.push_back(a.model->frame());
  }
  return s;
}

void RunReport::cost_frame(int frame, float time_s, const nlohmann::json& passes, const nlohmann::json& fj,
                           const nlohmann::json& culled, const CostSnapshot* snap) {
  // Each architecture's view: the functional counters with its costs merged in, pass by pass.
  for (size_t ai = 0; ai < archs_.size(); ++ai) {
    Arch& a = archs_[ai];
    nlohmann::json ap = passes;
    const auto& costs = snap ? snap->passes.at(ai) : a.model->pass_costs();
    TESSERA_CHECK(costs.size() == ap.size(), "the architecture model costs every pass of the frame");
    for (size_t i = 0; i < ap.size(); ++i) ap[i].update(costs[i].to_json());
    nlohmann::json af = fj;
    const PassCost& frame_cost = snap ? snap->frame.at(ai) : a.model->frame();
    af.update(frame_cost.to_json());
    // Culled passes never reach a model: the frame says how many it skipped.
    af["skipped"]["culled_passes"] = culled.size();
    a.skipped_empty_tiles += frame_cost.skipped_empty_tiles;
    TimelineFrame tf;
    tf.frame = frame;
    for (size_t i = 0; i < costs.size(); ++i) {
      const PassCost& c = costs[i];
      TimelinePass tp;
      tp.name = c.name;
      tp.kind = passes[i]["kind"];
      tp.mode = c.mode;
      tp.time_ms = c.time_ms;
      // Shares of the pass's time, so phases need no clock.
      const auto dram = c.units.find("dram");
      if (c.cycles > 0.0) {
        tp.binning_ms = c.time_ms * std::min(1.0, c.binning_cycles / c.cycles);
        if (dram != c.units.end()) tp.dram_busy_ms = c.time_ms * std::min(1.0, dram->second.busy_cycles / c.cycles);
      }
      tp.dram_bytes = c.dram_total_bytes();
      tp.tile_memory_bytes = c.onchip.peak_occupancy_bytes;
      tf.passes.push_back(std::move(tp));
    }
    a.timeline.push_back(std::move(tf));
    if (info_.frames > 1)
      a.frames.push_back({{"frame", frame}, {"time_s", time_s}, {"frame_counters", af}, {"passes", ap},
                          {"culled_passes", culled}});
    if (frame == info_.frames - 1) {
      a.last_frame = af;
      a.last_passes = ap;
      a.tiles = tiles_json(a.config["name"].get<std::string>(), info_.width, info_.height, costs);
      uint64_t most = 0;
      for (const PassCost& c : costs) {
        uint64_t total = 0;
        for (uint32_t n : c.primitives_per_tile) total += n;
        if (c.primitives_per_tile.empty() || total < most) continue;
        most = total;
        a.tiled_pass = c.name;
        a.tiles_x = c.tiles_x;
        a.tiles_y = c.tiles_y;
        a.tile_w = c.onchip.tile_width;
        a.tile_h = c.onchip.tile_height;
        a.primitives_per_tile = c.primitives_per_tile;
      }
    }
  }
  skipped_culled_passes_ += culled.size();
  if (info_.frames > 1)
    frames_json_.push_back({{"frame", frame}, {"time_s", time_s}, {"frame_counters", fj}, {"passes", passes},
                            {"culled_passes", culled}});
  if (frame == info_.frames - 1) {
    last_frame_ = fj;
    last_passes_ = passes;
    last_culled_ = culled;
  }
}

void RunReport::write_images() {
  // Temporary names are taken here, in order; the files are then encoded in parallel.
  std::vector<std::function<void()>> writes;
  const Texture& hdr = dev_.texture(last_out_.hdr);
  const Texture& disp = dev_.texture(last_out_.display);
  // frame.exr is the hdr target as half: when a captured target holds the same bits (the hdr image of the
  // pass that wrote it last), its file is the same file, copied instead of encoded twice.
  const std::string frame_exr = out_.file("frame.exr");
  const Capture::Image* same = nullptr;
  if (!info_.minimal_outputs && hdr.samples() == 1) {
    const size_t bytes = size_t(hdr.width()) * hdr.height() * hdr.texel_bytes();
    for (const Capture::Image& c : capture_->images)
      if (c.type == ExrPixel::Half && c.texels->format == hdr.format() && c.texels->width == hdr.width() &&
          c.texels->height == hdr.height() && c.texels->bytes.size() == bytes &&
          std::memcmp(c.texels->bytes.data(), hdr.data(0), bytes) == 0) {
        same = &c;
        break;
      }
  }
  if (!same)
    writes.push_back([&hdr, path = frame_exr] { write_texture_exr(path, hdr, ExrPixel::Half); });
  writes.push_back([&disp, path = out_.file("frame.png")] { write_png(path, disp.width(), disp.height(), disp.data(0)); });
  for (const EffectReference& r : last_out_.references) {
    ExrImage img;
    img.width = r.width;
    img.height = r.height;
    if (r.channels == 3) {
      img.names = {"R", "G", "B"};
      img.planes.assign(3, std::vector<float>(size_t(r.width) * r.height));
      for (size_t i = 0; i < img.planes[0].size(); ++i)
        for (int c = 0; c < 3; ++c) img.planes[size_t(c)][i] = r.image[3 * i + size_t(c)];
    } else {
      img.names = {"Y"};
      img.planes = {r.image};
    }
    writes.push_back([img = std::move(img), path = out_.file("reference/" + r.effect + ".exr")] { write_exr(path, img, ExrPixel::Float); });
    host_ms_["reference." + r.effect] = r.host_ms;
  }
  std::vector<std::function<void()>> copies;
  if (!info_.minimal_outputs) write_diagnostic_images(writes, copies, same ? same->texels.get() : nullptr, frame_exr);
  // On the captures' arena, beside their encodes still running; the copies of finished files after.
  for (auto& w : writes) capture_->run(std::move(w));
  capture_->wait();
  tbb::parallel_for(size_t(0), copies.size(), [&](size_t i) { copies[i](); });
}

// targets/, counters/ and overdraw.png (not in --outputs minimal); `writes` runs after this returns.
void RunReport::write_diagnostic_images(std::vector<std::function<void()>>& writes, std::vector<std::function<void()>>& copies,
                                        const TexelCopy* frame_exr_texels, const std::string& frame_exr) {
  const uint32_t W = info_.width, H = info_.height;
  // One encode per distinct copy (started when it was captured); the captures that share it get a
  // copy of its file once it is written.
  const std::vector<Capture::Image>& images = capture_->images;
  for (size_t i = 0; i < images.size(); ++i) {
    if (!images[i].encoded) continue;
    std::vector<std::string> to;
    for (size_t j = i + 1; j < images.size(); ++j)
      if (images[j].texels == images[i].texels && images[j].type == images[i].type) to.push_back(images[j].path);
    if (images[i].texels.get() == frame_exr_texels && images[i].type == ExrPixel::Half) to.push_back(frame_exr);
    for (const std::string& t : to) copies.push_back([from = images[i].path, t] { copy_file(from, t); });
  }
  // Counter planes are converted to float and summed into the overdraw map inside the tasks, in parallel
  // with the other encodes (the sum adds the passes in record order, as before).
  std::vector<const PassRecord*> geometry;
  for (const PassRecord& p : last_records_) {
    if (p.kind != PassKind::Geometry || !p.pixels) continue;
    geometry.push_back(&p);
    writes.push_back([&p, path = out_.file("counters/" + p.name + ".exr")] {
      const PixelCounts::Plane* src[3] = {&p.pixels->rasterized, &p.pixels->depth_passed, &p.pixels->shaded};
      const uint32_t w = p.pixels->width;
      write_exr_strips(path, w, p.pixels->height, {"rasterized", "depth_passed", "shaded"}, ExrPixel::Float,
                       [&](uint32_t y0, uint32_t y1, void* const* planes) {
                         for (size_t c = 0; c < 3; ++c)
                           std::copy(src[c]->begin() + ptrdiff_t(size_t(y0) * w), src[c]->begin() + ptrdiff_t(size_t(y1) * w),
                                     static_cast<float*>(planes[c]));
                       });
    });
  }
  writes.push_back([this, W, H, geometry = std::move(geometry), path = out_.file("overdraw.png")] {
    overdraw_.assign(size_t(W) * H, 0);
    for (const PassRecord* p : geometry)
      if (p->pixels->shaded.size() == overdraw_.size())
        for (size_t i = 0; i < overdraw_.size(); ++i) overdraw_[i] += p->pixels->shaded[i];
    write_heatmap_png(path, W, H, overdraw_.data(), "fragments shaded per pixel");
  });
}

void RunReport::write() {
  const auto t_write = std::chrono::steady_clock::now();
  if (images_) write_images();
  wait_frame_pngs();
  if (!archs_.empty()) host_ms_["model_pass_ends"] = model_pass_end_ms_;
  if (capture_->ms > 0.0) host_ms_["capture_targets"] = capture_->ms;
  host_ms_["write"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_write).count();

  if (!info_.minimal_outputs)
    for (const Arch& a : archs_) write_arch_pictures(a, archs_.size() == 1 ? "" : a.config["name"].get<std::string>() + "/");
  if (archs_.size() <= 1) {
    const Arch* arch = archs_.empty() ? nullptr : &archs_[0];
    out_.write_text("stats.json", stats_json(arch).dump(2) + "\n");
    out_.write_text("config.json", config_json(arch).dump(2) + "\n");
  } else {
    std::map<std::string, nlohmann::json> by_arch;
    for (const Arch& a : archs_) {
      const std::string name = a.config["name"];
      nlohmann::json st = stats_json(&a);
      out_.write_text(name + "/stats.json", st.dump(2) + "\n");
      out_.write_text(name + "/config.json", config_json(&a).dump(2) + "\n");
      by_arch[name] = st;
    }
    write_arch_comparison(by_arch, out_.path());
  }
  out_.commit();
}

// dram.svg (bytes per pass by category) and, for tilers, primitives_per_tile.png.
void RunReport::write_arch_pictures(const Arch& a, const std::string& prefix) {
  const std::string name = a.config["name"];
  out_.write_text(prefix + "dram.svg", dram_bar_chart_svg(a.last_passes, "DRAM bytes per pass on " + name));
  out_.write_text(prefix + "timeline.json", timeline_json(name, a.timeline).dump() + "\n");
  out_.write_text(prefix + "tiles.json", a.tiles.dump() + "\n");
  if (a.primitives_per_tile.empty() || !a.tile_w || !a.tile_h) return;
  const uint32_t W = info_.width, H = info_.height;
  std::vector<uint32_t> px(size_t(W) * H);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const uint32_t tx = std::min(x / a.tile_w, a.tiles_x - 1), ty = std::min(y / a.tile_h, a.tiles_y - 1);
      px[size_t(y) * W + x] = a.primitives_per_tile[size_t(ty) * a.tiles_x + tx];
    }
  write_heatmap_png(out_.file(prefix + "primitives_per_tile.png"), W, H, px.data(),
                    "primitives per " + std::to_string(a.tile_w) + "x" + std::to_string(a.tile_h) + " tile, " + a.tiled_pass);
}

nlohmann::json RunReport::stats_json(const Arch* arch) const {
  nlohmann::json stats;
  stats["tessera_version"] = kVersion;
  stats["scene"] = info_.scene_name;
  stats["workload"] = info_.workload;
  stats["arch"] = arch ? arch->config["name"].get<std::string>() : info_.arch;
  stats["width"] = info_.width;
  stats["height"] = info_.height;
  stats["frames_rendered"] = info_.frames;
  stats["frame"] = arch ? arch->last_frame : last_frame_;
  stats["passes"] = arch ? arch->last_passes : last_passes_;
  stats["culled_passes"] = last_culled_;
  stats["effects"] = effects_json(info_.effects);
  if (info_.frames > 1) stats["frames"] = arch ? arch->frames : frames_json_;
  if (arch && !arch->extra.is_null()) stats["sampling"] = arch->extra;
  if (arch && !arch->recost.is_null()) stats["recost"] = arch->recost;
  stats["host_ms"] = host_ms_;
  return stats;
}

nlohmann::json RunReport::config_json(const Arch* arch) const {
  nlohmann::json config;
  config["tessera_version"] = kVersion;
  config["scene"] = {{"name", info_.scene_name}, {"source", info_.scene_source}, {"triangles", info_.scene_triangles}};
  config["workload"] = {{"name", info_.workload}, {"options", info_.options}};
  config["effects"] = effects_json(info_.effects);
  if (info_.reference_spp) config["reference"] = {{"spp", info_.reference_spp}};
  if (arch) config["arch"] = arch->config;
  else if (!info_.arch_config.is_null()) config["arch"] = info_.arch_config;
  else config["arch"] = {{"name", info_.arch}};
  config["run"] = {{"width", info_.width}, {"height", info_.height}, {"frames", info_.frames}, {"fps", info_.fps},
                   {"lights", info_.lights}, {"threads", info_.threads}};
  config["camera"] = camera_json_;  // of the last frame
  return config;
}

std::string RunReport::skipped_line() const {
  std::string line = "tessera: skipped in the models:";
  for (size_t i = 0; i < archs_.size(); ++i)
    line += (i ? ", " : " ") + std::to_string(archs_[i].skipped_empty_tiles) + " empty tiles (" +
            archs_[i].config["name"].get<std::string>() + ")";
  line += std::string(archs_.empty() ? " " : "; ") + std::to_string(skipped_culled_passes_) + " culled pass" +
          (skipped_culled_passes_ == 1 ? "" : "es") + " (over " + std::to_string(info_.frames) + " frame" +
          (info_.frames == 1 ? "" : "s") + ")";
  return line;
}

}  // namespace tessera
