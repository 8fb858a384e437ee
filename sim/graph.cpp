#include "graph.h"

#include <algorithm>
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

RenderGraph::Handle RenderGraph::import_texture(const std::string& name, ResourceId id) {
  Res r;
  r.name = name;
  r.imported = true;
  r.id = id;
  r.desc = dev_.texture(id).desc();
  res_.push_back(r);
  return Handle(res_.size() - 1);
}

void RenderGraph::mark_output(Handle h) {
  TESSERA_CHECK(h >= 0 && size_t(h) < res_.size(), "mark_output of an unknown handle");
  res_[h].output = true;
}

void RenderGraph::add_pass(const std::string& name, PassKind kind, const Setup& setup, const Execute& exec) {
  Pass p;
  p.name = name;
  p.kind = kind;
  setup(p.b);
  p.exec = exec;
  passes_.push_back(std::move(p));
}

std::vector<RenderGraph::Handle> RenderGraph::written_by(const Pass& p) const {
  std::vector<Handle> w = p.b.writes_;
  for (const auto& a : p.b.attachments_) {
    w.push_back(a.texture);
    if (a.resolve_to >= 0) w.push_back(a.resolve_to);
  }
  return w;
}

void RenderGraph::compile() {
  const size_t n = passes_.size();
  culled_.clear();
  for (Pass& p : passes_) {
    p.store.clear();
    p.transient.clear();
  }
  // Backwards walk: a pass is needed if it has a side effect, writes an output or imported resource, or
  // writes something a needed later pass reads (or loads as an attachment).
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
    // What this pass writes is now produced here; earlier writers matter only if this pass reads or loads it.
    for (Handle h : written_by(p)) wanted.erase(h);
    for (Handle h : p.b.reads_) wanted.insert(h);
    for (const auto& a : p.b.attachments_)
      if (a.load == LoadOp::Load) wanted.insert(a.texture);
  }
  std::reverse(culled_.begin(), culled_.end());

  // Store ops and transience. An attachment is stored if it is an output or imported, or if a later
  // surviving pass reads or loads it before any pass overwrites it (renders it without LOAD or writes it
  // from compute). It is transient (memoryless on a tiler) if no other surviving pass touches the texture.
  auto touches = [&](const Pass& q, Handle h) {
    for (Handle r : q.b.reads_) if (r == h) return true;
    for (Handle w : written_by(q)) if (w == h) return true;
    return false;
  };
  for (size_t i = 0; i < n; ++i) {
    Pass& p = passes_[i];
    if (p.culled) continue;
    for (const auto& a : p.b.attachments_) {
      const Res& r = res_[a.texture];
      bool read_later = false;
      for (size_t j = i + 1; j < n; ++j) {
        const Pass& q = passes_[j];
        if (q.culled) continue;
        bool reads = std::find(q.b.reads_.begin(), q.b.reads_.end(), a.texture) != q.b.reads_.end();
        bool overwrites = std::find(q.b.writes_.begin(), q.b.writes_.end(), a.texture) != q.b.writes_.end();
        for (const auto& qa : q.b.attachments_) {
          if (qa.texture != a.texture) continue;
          if (qa.load == LoadOp::Load) reads = true;
          else overwrites = true;
        }
        if (reads) {
          read_later = true;
          break;
        }
        if (overwrites) break;
      }
      bool shared = false;
      for (size_t j = 0; j < n && !shared; ++j)
        if (j != i && !passes_[j].culled) shared = touches(passes_[j], a.texture);
      const bool keep = read_later || r.output || r.imported;
      p.store.push_back(keep ? StoreOp::Store : StoreOp::DontCare);
      p.transient.push_back(!keep && !shared && !r.imported);
    }
  }
  compiled_ = true;
}

ResourceId RenderGraph::physical(Handle h) const {
  TESSERA_CHECK(h >= 0 && size_t(h) < res_.size(), "unknown render graph handle");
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

void RenderGraph::execute() {
  if (!compiled_) compile();
  Context ctx(*this);
  for (Pass& p : passes_) {
    if (p.culled) continue;
    auto make = [&](Handle h) {
      if (res_[h].id == kNoResource) res_[h].id = dev_.create_texture(res_[h].desc);
    };
    for (Handle h : written_by(p)) make(h);
    for (Handle h : p.b.reads_) make(h);
    if (p.kind == PassKind::Compute) {
      p.exec(dev_, ctx);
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
      rp.attachments.push_back(ad);
    }
    dev_.begin_render_pass(rp);
    p.exec(dev_, ctx);
    dev_.end_render_pass();
  }
}

}  // namespace tessera
