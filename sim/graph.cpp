#include "graph.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>

#include "common.h"

namespace tessera {

RenderGraph::~RenderGraph() {
  for (const Res& r : res_)
    if (!r.imported && !r.output && r.id != kNoResource) dev_.destroy(r.id);
}

RenderGraph::Handle RenderGraph::create_texture(const TextureDesc& desc) {
  Res r;
  r.name = desc.name;
  r.desc = desc;
  res_.push_back(r);
  return Handle(res_.size() - 1);
}

RenderGraph::Handle RenderGraph::create_buffer(const std::string& name, size_t size_bytes) {
  Res r;
  r.name = name;
  r.buffer = true;
  r.buffer_bytes = std::max<size_t>(size_bytes, 4);
  res_.push_back(r);
  return Handle(res_.size() - 1);
}

RenderGraph::Handle RenderGraph::import_texture(const std::string& name, ResourceId id) {
  Res r;
  r.name = name;
  r.imported = true;
  r.id = id;
  r.desc = dev_.texture(id).desc();
  res_.push_back(r);
  return Handle(res_.size() - 1);
}

void RenderGraph::count_in_estimate(Handle h) {
  check(h, "count_in_estimate");
  TESSERA_CHECK(res_[h].imported && !res_[h].buffer, "count_in_estimate of " + res_[h].name + ", not an imported texture");
  res_[h].counted = true;
}

RenderGraph::Handle RenderGraph::import_buffer(const std::string& name, ResourceId id) {
  Res r;
  r.name = name;
  r.buffer = true;
  r.imported = true;
  r.id = id;
  r.buffer_bytes = dev_.buffer(id).bytes.size();
  res_.push_back(r);
  return Handle(res_.size() - 1);
}

void RenderGraph::check(Handle h, const char* what) const {
  TESSERA_CHECK(h >= 0 && size_t(h) < res_.size(), std::string(what) + " of an unknown render graph handle");
}

void RenderGraph::mark_output(Handle h) {
  check(h, "mark_output");
  res_[h].output = true;
}

bool RenderGraph::is_buffer(Handle h) const {
  check(h, "is_buffer");
  return res_[h].buffer;
}
const std::string& RenderGraph::name(Handle h) const {
  check(h, "name");
  return res_[h].name;
}
const TextureDesc& RenderGraph::texture_desc(Handle h) const {
  check(h, "texture_desc");
  TESSERA_CHECK(!res_[h].buffer, "texture_desc of buffer '" + res_[h].name + "'");
  return res_[h].desc;
}

void RenderGraph::add_pass(const std::string& name, PassKind kind, const Setup& setup, const Execute& exec) {
  TESSERA_CHECK(!compiled_, "pass '" + name + "' added after compile()");
  Pass p;
  p.name = name;
  p.kind = kind;
  setup(p.b);
  for (const auto& a : p.b.reads_) check(a.h, ("read by pass '" + name + "'").c_str());
  for (const auto& a : p.b.writes_) check(a.h, ("written by pass '" + name + "'").c_str());
  for (const auto& a : p.b.attachments_) {
    check(a.texture, ("attachment of pass '" + name + "'").c_str());
    TESSERA_CHECK(!res_[a.texture].buffer, "buffer '" + res_[a.texture].name + "' attached to pass '" + name + "'");
    if (a.resolve_to >= 0) check(a.resolve_to, ("resolve target of pass '" + name + "'").c_str());
  }
  TESSERA_CHECK(kind != PassKind::Compute || p.b.attachments_.empty(), "compute pass '" + name + "' has attachments");
  TESSERA_CHECK(kind == PassKind::Compute || !p.b.attachments_.empty(), "graphics pass '" + name + "' has no attachments");
  p.exec = exec;
  passes_.push_back(std::move(p));
}

std::vector<RenderGraph::Handle> RenderGraph::written_by(const Pass& p) const {
  std::vector<Handle> w;
  for (const auto& a : p.b.writes_) w.push_back(a.h);
  for (const auto& a : p.b.attachments_) {
    w.push_back(a.texture);
    if (a.resolve_to >= 0) w.push_back(a.resolve_to);
  }
  std::sort(w.begin(), w.end());
  w.erase(std::unique(w.begin(), w.end()), w.end());
  return w;
}

std::vector<RenderGraph::Handle> RenderGraph::overwritten_by(const Pass& p) const {
  auto whole = [&](Handle h, uint32_t level, uint32_t layer) {
    const TextureDesc& d = res_[h].desc;
    return level == 0 && layer == 0 && d.mip_levels == 1 && d.layers == 1 && d.depth == 1;
  };
  std::vector<Handle> w;
  for (const auto& a : p.b.attachments_) {
    if (a.load != LoadOp::Load && whole(a.texture, a.level, a.layer)) w.push_back(a.texture);
    if (a.resolve_to >= 0 && whole(a.resolve_to, 0, 0)) w.push_back(a.resolve_to);
  }
  return w;
}

std::vector<RenderGraph::Handle> RenderGraph::read_by(const Pass& p) const {
  std::vector<Handle> r;
  for (const auto& a : p.b.reads_) r.push_back(a.h);
  for (const auto& a : p.b.attachments_)
    if (a.load == LoadOp::Load) r.push_back(a.texture);
  return r;
}

void RenderGraph::check_usage() const {
  // Misuse that would silently give garbage on a GPU is an internal error naming the pass and texture.
  std::vector<uint8_t> written(res_.size(), 0);
  for (size_t h = 0; h < res_.size(); ++h) written[h] = res_[h].imported;
  for (const Pass& p : passes_) {
    for (const auto& r : p.b.reads_) {
      if (res_[r.h].buffer) continue;  // buffers start zero-filled, reading them first is defined
      // A compute pass may write a texture in one dispatch and read it in the next.
      bool self = false;
      for (const auto& w : p.b.writes_) self |= w.h == r.h;
      if (!written[r.h] && !self)
        throw InternalError("render graph: pass '" + p.name + "' reads '" + res_[r.h].name +
                            "', which no earlier pass writes (its contents would be undefined)");
    }
    // A texture sampled by a pass that also renders to the same view of it is a feedback loop, unless it
    // is only read at the same pixel as a subpass input attachment, or it is the depth attachment (read-only
    // depth: depth test without writes, and sampled).
    for (size_t i = 0; i < p.b.attachments_.size(); ++i) {
      const Attachment& a = p.b.attachments_[i];
      const bool depth = is_depth_stencil(res_[a.texture].desc.format);
      bool input = false;
      for (const SubpassDesc& sp : p.b.subpasses_)
        input |= std::find(sp.inputs.begin(), sp.inputs.end(), int(i)) != sp.inputs.end();
      if (depth || input) continue;
      for (const auto& r : p.b.reads_)
        if (r.h == a.texture && r.view.level == a.level && r.view.layer == a.layer)
          throw InternalError("render graph: pass '" + p.name + "' samples '" + res_[a.texture].name +
                              "' while rendering to it as a colour attachment (a feedback loop; read it as a subpass input "
                              "attachment or from a copy)");
    }
    for (Handle h : written_by(p)) written[h] = 1;
  }
}

void RenderGraph::compile() {
  check_usage();
  const size_t n = passes_.size();
  culled_.clear();
  uses_.clear();
  for (Pass& p : passes_) {
    p.store.clear();
    p.transient.clear();
  }
  // Backwards walk: a pass is needed if it has a side effect, writes an output or imported resource, or
  // writes something a needed later pass reads (or loads as an attachment). What it replaces whole is
  // produced here, so earlier writers of it matter only if this pass itself reads it; what it writes in
  // part (storage writes, one mip level, a buffer range) leaves earlier writers needed.
  std::set<Handle> wanted;
  for (size_t i = n; i-- > 0;) {
    Pass& p = passes_[i];
    bool needed = p.b.side_effect_;
    for (Handle h : written_by(p)) needed |= res_[h].output || res_[h].imported || wanted.count(h) > 0;
    p.culled = !needed;
    if (p.culled) {
      std::string what;
      for (Handle h : written_by(p)) what += (what.empty() ? "" : ", ") + res_[h].name;
      culled_.push_back({p.name, "no pass or output consumes what it writes (" + what + ")"});
      continue;
    }
    for (Handle h : overwritten_by(p)) wanted.erase(h);
    for (Handle h : read_by(p)) wanted.insert(h);
  }
  std::reverse(culled_.begin(), culled_.end());
  culled_.insert(culled_.end(), skipped_.begin(), skipped_.end());

  // Versions and lifetimes over the surviving passes, in order.
  std::vector<uint32_t> version(res_.size(), 0);
  for (Res& r : res_) r.first = r.last = -1;
  auto touch = [&](Handle h, int i) {
    if (res_[h].first < 0) res_[h].first = i;
    res_[h].last = i;
  };
  for (size_t i = 0; i < n; ++i) {
    const Pass& p = passes_[i];
    if (p.culled) continue;
    PassUses u;
    u.pass = p.name;
    for (const auto& a : p.b.reads_) u.reads.push_back({res_[a.h].name, a.view, version[a.h]});
    for (const auto& a : p.b.attachments_)
      if (a.load == LoadOp::Load) u.reads.push_back({res_[a.texture].name, {a.level, a.layer}, version[a.texture]});
    for (Handle h : read_by(p)) touch(h, int(i));
    std::vector<Handle> w = written_by(p);
    for (Handle h : w) {
      ++version[h];
      touch(h, int(i));
    }
    for (const auto& a : p.b.writes_) u.writes.push_back({res_[a.h].name, a.view, version[a.h]});
    for (const auto& a : p.b.attachments_) {
      u.writes.push_back({res_[a.texture].name, {a.level, a.layer}, version[a.texture]});
      if (a.resolve_to >= 0) u.writes.push_back({res_[a.resolve_to].name, {}, version[a.resolve_to]});
    }
    uses_.push_back(std::move(u));
  }

  // Store ops and transience. An attachment is stored if it is an output or imported, or if a later
  // surviving pass reads or loads it before any pass replaces it whole. It is transient (memoryless on
  // a tiler) if no other surviving pass touches the texture.
  for (size_t i = 0; i < n; ++i) {
    Pass& p = passes_[i];
    if (p.culled) continue;
    for (const auto& a : p.b.attachments_) {
      const Res& r = res_[a.texture];
      bool read_later = false;
      for (size_t j = i + 1; j < n && !read_later; ++j) {
        const Pass& q = passes_[j];
        if (q.culled) continue;
        const std::vector<Handle> reads = read_by(q), over = overwritten_by(q);
        if (std::find(reads.begin(), reads.end(), a.texture) != reads.end()) read_later = true;
        else if (std::find(over.begin(), over.end(), a.texture) != over.end()) break;
      }
      const bool shared = r.first != int(i) || r.last != int(i);
      const bool keep = read_later || r.output || r.imported;
      p.store.push_back(keep ? StoreOp::Store : StoreOp::DontCare);
      p.transient.push_back(!keep && !shared && !r.imported);
    }
  }
  compiled_ = true;
}

std::pair<int, int> RenderGraph::lifetime(Handle h) const {
  check(h, "lifetime");
  return {res_[h].first, res_[h].last};
}

ResourceId RenderGraph::physical(Handle h) const {
  check(h, "physical");
  TESSERA_CHECK(res_[h].id != kNoResource, "resource '" + res_[h].name + "' used before it was made");
  return res_[h].id;
}

const RenderGraph::Pass& RenderGraph::find(const std::string& name) const {
  for (const auto& p : passes_)
    if (p.name == name) return p;
  throw InternalError("no pass named " + name);
}
StoreOp RenderGraph::store_op(const std::string& pass, int a) const { return find(pass).store.at(a); }
bool RenderGraph::transient(const std::string& pass, int a) const { return find(pass).transient.at(a); }

uint64_t memory_limit_bytes() {
  if (const char* env = std::getenv("TESSERA_MEMORY_LIMIT_BYTES")) {
    char* end = nullptr;
    const unsigned long long v = std::strtoull(env, &end, 10);
    if (end == env || *end != '\0')
      throw InputError(std::string("TESSERA_MEMORY_LIMIT_BYTES: expected a byte count, got '") + env + "'");
    return v;
  }
  std::ifstream f("/proc/meminfo");
  std::string key;
  uint64_t kib = 0;
  std::string unit;
  while (f >> key >> kib >> unit)
    if (key == "MemAvailable:") return kib * 1024;
  return std::numeric_limits<uint64_t>::max();  // unknown: no limit
}

uint64_t texture_bytes(const TextureDesc& d) {
  const uint32_t levels = d.mip_levels ? d.mip_levels : full_mip_count(d.width, d.height, d.depth);
  uint64_t total = 0;
  for (uint32_t l = 0; l < levels; ++l)
    total += uint64_t(std::max(1u, d.width >> l)) * std::max(1u, d.height >> l) * std::max(1u, d.depth >> l) * d.layers *
             d.samples * format_info(d.format).bytes;
  return total;
}

uint64_t RenderGraph::resident_estimated_bytes() const {
  TESSERA_CHECK(compiled_, "RenderGraph::resident_estimated_bytes after compile()");
  uint64_t total = 0;
  for (const Res& r : res_)
    if (r.counted) total += texture_bytes(r.desc);
  return total;
}

uint64_t RenderGraph::estimated_bytes() const {
  TESSERA_CHECK(compiled_, "RenderGraph::estimated_bytes after compile()");
  std::vector<uint8_t> used(res_.size(), 0);
  for (const Pass& p : passes_) {
    if (p.culled) continue;
    for (Handle h : written_by(p)) used[h] = 1;
    for (const auto& a : p.b.reads_) used[a.h] = 1;
  }
  uint64_t total = 0;
  for (size_t h = 0; h < res_.size(); ++h) {
    const Res& r = res_[h];
    if (!r.counted && (!used[h] || r.imported || r.id != kNoResource)) continue;
    total += r.buffer ? r.buffer_bytes : texture_bytes(r.desc);
  }
  // Each surviving render pass keeps per-pixel counter images with its record until the frame's records
  // are cleared (Device::passes(), PixelCounts: three 32-bit planes of its render area, the first
  // attachment's level).
  constexpr uint64_t kCounterImageBytesPerPixel = 3 * sizeof(uint32_t);
  for (const Pass& p : passes_) {
    if (p.culled || p.kind == PassKind::Compute || p.b.attachments_.empty()) continue;
    const Attachment& a = p.b.attachments_[0];
    const TextureDesc& d = res_[a.texture].desc;
    total += uint64_t(std::max(1u, d.width >> a.level)) * std::max(1u, d.height >> a.level) * kCounterImageBytesPerPixel;
  }
  return total;
}

void RenderGraph::execute() {
  if (!compiled_) compile();
  // Refuse before the first allocation rather than be killed by the OS part-way through a frame.
  // The counted imported textures (histories) exist already: under the host's MemAvailable they are out of
  // it, so they are added back; a fixed TESSERA_MEMORY_LIMIT_BYTES covers them like everything else.
  const uint64_t need = estimated_bytes();
  uint64_t limit = memory_limit_bytes();
  if (!std::getenv("TESSERA_MEMORY_LIMIT_BYTES") && limit != std::numeric_limits<uint64_t>::max()) limit += resident_estimated_bytes();
  if (need > limit) {
    char msg[256];
    std::snprintf(msg, sizeof msg, "the frame's render targets and buffers need %.2f GiB, more than the %.2f GiB of memory available "
                  "(lower --width/--height, MSAA or the effects)", double(need) / (1ull << 30), double(limit) / (1ull << 30));
    throw InputError(msg);
  }
  Context ctx(*this);
  auto make = [&](Handle h) {
    Res& r = res_[h];
    if (r.id != kNoResource) return;
    r.id = r.buffer ? dev_.create_buffer(r.name, r.buffer_bytes) : dev_.create_texture(r.desc);
  };
  for (Pass& p : passes_) {
    if (p.culled) continue;
    for (Handle h : written_by(p)) make(h);
    for (const auto& a : p.b.reads_) make(a.h);
    if (p.kind == PassKind::Compute) {
      dev_.begin_compute_pass(p.name);
      p.exec(dev_, ctx);
      dev_.end_compute_pass();
      continue;
    }
    RenderPassDesc rp;
    rp.name = p.name;
    rp.kind = p.kind;
    rp.subpasses = p.b.subpasses_;
    for (size_t i = 0; i < p.b.attachments_.size(); ++i) {
      const Attachment& a = p.b.attachments_[i];
      AttachmentDesc ad;
      ad.name = res_[a.texture].name;
      ad.texture = res_[a.texture].id;
      ad.load = a.load;
      ad.store = p.store[i];
      ad.transient = p.transient[i];
      ad.clear_color = a.clear_color;
      ad.clear_depth = a.clear_depth;
      ad.clear_stencil = a.clear_stencil;
      ad.resolve_to = a.resolve_to >= 0 ? res_[a.resolve_to].id : kNoResource;
      ad.level = a.level;
      ad.layer = a.layer;
      rp.attachments.push_back(ad);
    }
    dev_.begin_render_pass(rp);
    p.exec(dev_, ctx);
    dev_.end_render_pass();
  }
}

}  // namespace tessera
