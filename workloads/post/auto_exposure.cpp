// Effect "auto-exposure": the exposure the tone map applies, computed on the GPU side and left in the
// `exposure` buffer (ExposureRecord), which the tone map reads; the host never sees it. One compute pass
// of two dispatches over the sanitised `hdr`:
//  1. per 16x16 workgroup: the sum of log(1e-4 + L) and the pixel count into a partials buffer
//     (log-average, ev100), or a log2-luminance histogram (auto-exposure.bins bins over
//     [min_ev, max_ev]) built in the group and added to a global one;
//  2. one workgroup: the scene luminance (Reinhard 2002's log average exp(mean log(delta + L)); or the
//     mean log2 luminance of the histogram's 50%..95% band, Unity PostProcessing v2's default), adapted
//     over time, L += (Lt - L)(1 - exp(-dt speed)), from the history texture `auto_exposure.adapted`
//     (luminance and time of the previous frame; no adaptation on the first frame), then the exposure:
//     key / L (log-average, histogram), or 1 / (1.2 x 2^EV100) with EV100 = log2(L x 100 / 12.5)
//     (Lagarde & de Rousiers 2014, ev100).
// Partial sums are summed in workgroup order and histogram counts are integers, so the result is the
// same for any thread count.
#include <algorithm>
#include <atomic>
#include <cmath>

#include "post_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

enum class Method : uint32_t { LogAverage = 0, Histogram, Ev100 };
constexpr uint32_t kGroupPx = 16;

struct AeUniforms {
  uint32_t width = 0, height = 0, groups_x = 0, groups_y = 0;
  uint32_t method = 0, bins = 128, history_valid = 0, pad0 = 0;
  float min_ev = -12.0f, max_ev = 12.0f, low = 0.5f, high = 0.95f;
  float key = 0.18f, speed = 1.5f, time_s = 0.0f, compensation_ev = 0.0f;
};

enum : int { kHdr = 0, kPrev = 1 };        // sampled
enum : int { kAdapted = 0 };               // storage texture
enum : int { kPartials = 0, kExposure = 1 };  // storage buffers

class AeGatherCS final : public ComputeShader {
 public:
  const char* name() const override { return "auto_exposure.gather"; }
  glm::uvec3 local_size() const override { return {kGroupPx, kGroupPx, 1}; }
  ShaderCost cost() const override { return {24, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const AeUniforms& u = ctx.res->u<AeUniforms>();
    const uint32_t x0 = ctx.group_id.x * kGroupPx, y0 = ctx.group_id.y * kGroupPx;
    const uint32_t x1 = std::min(u.width, x0 + kGroupPx), y1 = std::min(u.height, y0 + kGroupPx);
    uint8_t* out = ctx.rw_buffers[kPartials]->bytes.data();
    if (Method(u.method) == Method::Histogram) {
      uint32_t local[256] = {};
      const float scale = float(u.bins) / (u.max_ev - u.min_ev);
      for (uint32_t y = y0; y < y1; ++y)
        for (uint32_t x = x0; x < x1; ++x) {
          const float L = luminance(glm::vec3(ctx.fetch(kHdr, glm::ivec2(x, y))));
          const float ev = std::log2(std::max(L, 1e-10f));
          const int bin = std::clamp(int(std::floor((ev - u.min_ev) * scale)), 0, int(u.bins) - 1);
          ++local[bin];
        }
      // The group's shared-memory histogram merged into the global one: one atomic per non-empty bin.
      uint32_t* global = reinterpret_cast<uint32_t*>(out);
      for (uint32_t b = 0; b < u.bins; ++b) {
        if (!local[b]) continue;
        std::atomic_ref<uint32_t>(global[b]).fetch_add(local[b], std::memory_order_relaxed);
        ctx.counters->buffer_bytes_written += 4;
      }
      return;
    }
    float sum = 0.0f;
    for (uint32_t y = y0; y < y1; ++y)
      for (uint32_t x = x0; x < x1; ++x)
        sum += std::log(1e-4f + luminance(glm::vec3(ctx.fetch(kHdr, glm::ivec2(x, y)))));
    float* slot = reinterpret_cast<float*>(out) + 2 * (ctx.group_id.y * u.groups_x + ctx.group_id.x);
    slot[0] = sum;
    slot[1] = float((x1 - x0) * (y1 - y0));
    ctx.counters->buffer_bytes_written += 8;
  }
};

class AeResolveCS final : public ComputeShader {
 public:
  const char* name() const override { return "auto_exposure.resolve"; }
  glm::uvec3 local_size() const override { return {256, 1, 1}; }
  ShaderCost cost() const override { return {64, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const AeUniforms& u = ctx.res->u<AeUniforms>();
    const uint8_t* in = ctx.rw_buffers[kPartials]->bytes.data();
    float target = 0.18f;
    if (Method(u.method) == Method::Histogram) {
      const uint32_t* hist = reinterpret_cast<const uint32_t*>(in);
      double total = 0.0;
      for (uint32_t b = 0; b < u.bins; ++b) total += hist[b];
      // Mean log2 luminance of the pixels between the low and high fractions of the sorted histogram.
      const double lo = total * u.low, hi = total * u.high;
      double below = 0.0, weight = 0.0, sum = 0.0;
      const double bin_ev = double(u.max_ev - u.min_ev) / u.bins;
      for (uint32_t b = 0; b < u.bins; ++b) {
        const double n = hist[b];
        const double take = std::max(0.0, std::min(below + n, hi) - std::max(below, lo));
        sum += take * (u.min_ev + (b + 0.5) * bin_ev);
        weight += take;
        below += n;
      }
      ctx.counters->buffer_bytes_read += 4ull * u.bins;
      if (TexelSink* sink = buffer_sink(ctx.sampling); sink && u.bins) {
        const uint64_t at = ctx.rw_buffers[kPartials]->base_address;  // the histogram, one vector read
        sink->on_buffer_reads(&at, 1, 4 * u.bins);
      }
      target = float(std::exp2(weight > 0.0 ? sum / weight : 0.0));
    } else {
      const float* p = reinterpret_cast<const float*>(in);
      double s = 0.0, n = 0.0;
      for (uint32_t g = 0; g < u.groups_x * u.groups_y; ++g) s += p[2 * g], n += p[2 * g + 1];
      ctx.counters->buffer_bytes_read += 8ull * u.groups_x * u.groups_y;
      if (TexelSink* sink = buffer_sink(ctx.sampling); sink && u.groups_x * u.groups_y != 0) {
        const uint64_t at = ctx.rw_buffers[kPartials]->base_address;  // the groups' partial sums, one vector read
        sink->on_buffer_reads(&at, 1, 8 * u.groups_x * u.groups_y);
      }
      target = float(std::exp(n > 0.0 ? s / n : std::log(0.18)));
    }
    target = std::max(target, 1e-6f);
    float adapted = target;
    if (u.history_valid) {
      const glm::vec4 prev = ctx.fetch(kPrev, glm::ivec2(0, 0));
      const float dt = std::max(0.0f, u.time_s - prev.g);
      adapted = prev.r + (target - prev.r) * (1.0f - std::exp(-dt * u.speed));
    }
    ExposureRecord r;
    r.average_luminance = target;
    r.adapted_luminance = adapted;
    const float comp = std::exp2(u.compensation_ev);
    if (Method(u.method) == Method::Ev100) {
      const float ev100 = std::log2(adapted * 100.0f / 12.5f);
      r.exposure = comp / (1.2f * std::exp2(ev100));
    } else {
      r.exposure = comp * u.key / adapted;
    }
    std::memcpy(ctx.rw_buffers[kExposure]->bytes.data(), &r, sizeof r);
    ctx.counters->buffer_bytes_written += sizeof r;
    ctx.store(kAdapted, 0, 0, 0, 0, glm::vec4(adapted, u.time_s, 0.0f, 0.0f));
  }
};

const AeGatherCS* gather_cs() {
  static const AeGatherCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const AeResolveCS* resolve_cs() {
  static const AeResolveCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (gather_cs(), resolve_cs(), true);

class AutoExposure final : public Effect {
 public:
  std::string name() const override { return "auto-exposure"; }
  std::string description() const override {
    return "automatic exposure on the GPU: log-average, 50..95% band of a log-luminance histogram, or EV100; "
           "temporal adaptation; read by the tone map from a buffer";
  }
  std::vector<OptionSpec> options() const override {
    return {{"method", "histogram", {"log-average", "histogram", "ev100"},
             "log-average: key / exp(mean log(1e-4 + L)); histogram: key / 2^(mean log2 L of the 50..95% band); ev100: "
             "1 / (1.2 2^EV100) of the log average (Lagarde & de Rousiers 2014)"},
            {"bins", "128", {}, "histogram bins, 64..256"},
            {"min_ev", "-12", {}, "histogram range: lowest log2 luminance"},
            {"max_ev", "12", {}, "histogram range: highest log2 luminance (> min_ev)"},
            {"low", "0.5", {}, "histogram band: fraction of pixels below it ignored (0..1)"},
            {"high", "0.95", {}, "histogram band: fraction of pixels above it ignored (low..1)"},
            {"key", "0.18", {}, "mid grey the scene luminance maps to (log-average, histogram)"},
            {"speed", "1.5", {}, "adaptation rate k in 1/s: L += (Lt - L)(1 - exp(-dt k)); 0 keeps the first frame's"},
            {"compensation_ev", "0", {}, "exposure compensation in stops"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    const std::string m = v.at("method");
    u_.method = uint32_t(m == "log-average" ? Method::LogAverage : m == "histogram" ? Method::Histogram : Method::Ev100);
    u_.bins = parse_count(v.at("bins"), "auto-exposure.bins", 64, 256);
    auto number = [&](const char* k) {
      const std::string s = v.at(k);
      char* end = nullptr;
      const float x = std::strtof(s.c_str(), &end);
      if (s.empty() || *end || !std::isfinite(x))
        throw InputError(std::string("--set auto-exposure.") + k + ": expected a number, got '" + s + "'");
      return x;
    };
    u_.min_ev = number("min_ev");
    u_.max_ev = number("max_ev");
    if (!(u_.max_ev > u_.min_ev)) throw InputError("--set auto-exposure.max_ev: must be greater than min_ev");
    u_.low = number("low");
    u_.high = number("high");
    if (!(u_.low >= 0.0f && u_.low < u_.high && u_.high <= 1.0f))
      throw InputError("--set auto-exposure.low/high: need 0 <= low < high <= 1, got " + v.at("low") + ", " + v.at("high"));
    u_.key = parse_number(v.at("key"), "auto-exposure.key");
    u_.speed = parse_number(v.at("speed"), "auto-exposure.speed", true);
    u_.compensation_ev = number("compensation_ev");
  }
  Stage stage() const override { return Stage::Exposure; }
  std::vector<std::string> reads() const override { return {"hdr"}; }
  std::vector<std::string> writes() const override { return {"exposure"}; }
  void build(FrameBuild& f) override {
    sanitise_hdr(f);
    const RenderGraph::Handle hdr = f.board.get("hdr");
    AeUniforms u = u_;
    u.width = f.graph.texture_desc(hdr).width;
    u.height = f.graph.texture_desc(hdr).height;
    u.groups_x = (u.width + kGroupPx - 1) / kGroupPx;
    u.groups_y = (u.height + kGroupPx - 1) / kGroupPx;
    u.time_s = f.in.time_s;
    TextureDesc hd;
    hd.name = "auto_exposure.adapted";
    hd.format = Format::RGBA32F;
    const FrameBuild::History hist = f.history("auto_exposure.adapted", hd);
    u.history_valid = hist.valid ? 1u : 0u;
    const size_t partial_bytes = u.method == uint32_t(Method::Histogram) ? 4ull * u.bins : 8ull * u.groups_x * u.groups_y;
    const RenderGraph::Handle partials = f.graph.create_buffer("auto_exposure.partials", partial_bytes);
    const RenderGraph::Handle exposure = f.graph.create_buffer("exposure", kExposureBytes);
    struct Data {
      RenderGraph::Handle hdr = -1, prev = -1, cur = -1, partials = -1, exposure = -1;
      AeUniforms u;
    };
    f.graph.add_pass<Data>(
        "auto_exposure", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& d) {
          d.hdr = hdr;
          d.prev = hist.previous;
          d.cur = hist.current;
          d.partials = partials;
          d.exposure = exposure;
          d.u = u;
          b.read(hdr);
          b.read(hist.previous);
          b.write(partials);
          b.read(partials);
          b.write(exposure);
          b.write(hist.current);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          DispatchCommand cmd;
          cmd.cs = gather_cs();
          cmd.groups = {d.u.groups_x, d.u.groups_y, 1};
          cmd.bindings.set_uniforms(d.u);
          cmd.bindings.textures[kHdr] = ctx(d.hdr);
          cmd.bindings.samplers[kHdr] = nearest_clamp_sampler();
          cmd.rw_buffers[kPartials] = ctx(d.partials);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
          DispatchCommand r;
          r.cs = resolve_cs();
          r.groups = {1, 1, 1};
          r.bindings.set_uniforms(d.u);
          r.bindings.textures[kPrev] = ctx(d.prev);
          r.bindings.samplers[kPrev] = nearest_clamp_sampler();
          r.rw_buffers[kPartials] = ctx(d.partials);
          r.rw_buffers[kExposure] = ctx(d.exposure);
          r.rw_textures[kAdapted] = ctx(d.cur);
          dev.dispatch(r);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        });
    f.board.put("exposure", exposure);
  }

 private:
  AeUniforms u_;
};

const bool registered = (register_effect("auto-exposure", [] { return std::make_unique<AutoExposure>(); }), true);

}  // namespace

}  // namespace tessera
