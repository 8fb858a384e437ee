// One device, several observers: the run's target capture and one architecture model per --arch entry
// all see the same events of one functional run (images never depend on the architecture).
#pragma once
#include <memory>
#include <mutex>
#include <vector>

#include "device.h"
#include "vertex_stage.h"

namespace tessera {

class ObserverFanOut final : public PipelineObserver {
 public:
  void add(PipelineObserver* o) {
    if (o) observers_.push_back(o);
  }
  void begin_pass(const RenderPassDesc& d) override {
    for (auto* o : observers_) o->begin_pass(d);
  }
  void on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds, size_t count) override {
    for (auto* o : observers_) o->on_primitives(draw, primitive, bounds, count);
  }
  TexelSink* texel_sink(uint32_t tile) override {
    // One composite sink per raster tile (or compute chunk) index; an index is worked on by one thread
    // at a time, and the slots are made up front so no container grows while tiles run in parallel.
    // The device keeps indices below kMaxTexelSinks, and the vertex stage's at kVertexSinkIndex; a
    // larger one would get no sink rather than a shared one.
    if (tile >= kMaxTiles) return nullptr;
    // Made on the first call (3 MB of slots: a fifth of a small fast recost, which never asks for one).
    std::call_once(sinks_made_, [this] { sinks_ = std::make_unique<Sinks[]>(kMaxTiles); });
    Sinks& s = sinks_[tile];
    s.sinks.clear();
    s.wants_buffer_reads = s.wants_buffer_writes = false;
    for (auto* o : observers_)
      if (TexelSink* t = o->texel_sink(tile))
        s.sinks.push_back(t), s.wants_buffer_reads |= t->wants_buffer_reads, s.wants_buffer_writes |= t->wants_buffer_writes;
    if (s.sinks.empty()) return nullptr;
    return s.sinks.size() == 1 ? s.sinks[0] : &s;
  }
  void on_tile(uint32_t index, const ScreenTile& tile, uint32_t primitives, const Counters& c) override {
    for (auto* o : observers_) o->on_tile(index, tile, primitives, c);
  }
  void on_draw(const DrawCommand& cmd) override {
    for (auto* o : observers_) o->on_draw(cmd);
  }
  void on_next_subpass() override {
    for (auto* o : observers_) o->on_next_subpass();
  }
  void on_dispatch(const DispatchCommand& cmd) override {
    for (auto* o : observers_) o->on_dispatch(cmd);
  }
  void end_pass(const PassRecord& r) override {
    for (auto* o : observers_) o->end_pass(r);
  }

 private:
  static constexpr uint32_t kMaxTiles = kTexelSinkSlots;
  struct Sinks final : TexelSink {
    std::vector<TexelSink*> sinks;
    void on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) override {
      for (auto* s : sinks) s->on_texels(addresses, count, texel_bytes);
    }
    void on_quad(const QuadEvent& q, const Counters& c) override {
      for (auto* s : sinks) s->on_quad(q, c);
    }
    void on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) override {
      for (auto* s : sinks)
        if (s->wants_buffer_reads) s->on_buffer_reads(addresses, count, bytes);
    }
    void on_buffer_writes(const uint64_t* addresses, uint32_t count, uint32_t bytes) override {
      for (auto* s : sinks)
        if (s->wants_buffer_writes) s->on_buffer_writes(addresses, count, bytes);
    }
  };
  std::vector<PipelineObserver*> observers_;
  std::once_flag sinks_made_;
  std::unique_ptr<Sinks[]> sinks_;
};

}  // namespace tessera
