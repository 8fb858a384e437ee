#include "frame_renderer.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <glm/gtc/matrix_transform.hpp>
#include <cstring>
#include <queue>

#include "sim/common.h"

namespace tessera {

namespace {
std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}
}  // namespace

const char* to_string(Stage s) {
  switch (s) {
    case Stage::Geometry: return "geometry";
    case Stage::AmbientOcclusion: return "ambient-occlusion";
    case Stage::Lighting: return "lighting";
    case Stage::ScreenSpaceLighting: return "screen-space-lighting";
    case Stage::Sky: return "sky";
    case Stage::Volumetrics: return "volumetrics";
    case Stage::DepthOfField: return "depth-of-field";
    case Stage::MotionBlur: return "motion-blur";
    case Stage::Bloom: return "bloom";
    case Stage::Exposure: return "exposure";
    case Stage::ToneMap: return "tone-map";
    case Stage::Grade: return "grade";
  }
  return "?";
}

glm::mat4 make_projection(float fovy_rad, float aspect, float znear, float zfar, bool reversed_z) {
  glm::mat4 p = glm::perspectiveRH_ZO(fovy_rad, aspect, znear, zfar);
  if (reversed_z) {
    p[2][2] = znear / (zfar - znear);
    p[3][2] = zfar * znear / (zfar - znear);
  }
  return p;
}

ViewUniforms make_view_uniforms(const FrameInput& in, bool reversed_z) {
  ViewUniforms view;
  view.view = in.view;
  view.proj = in.proj;
  view.view_proj = in.proj * in.view;
  view.inv_view = glm::inverse(in.view);
  view.inv_proj = glm::inverse(in.proj);
  view.inv_view_proj = glm::inverse(view.view_proj);
  view.prev_view_proj = view.view_proj;
  view.camera_pos = glm::vec4(in.camera.eye, 1.0f);
  view.viewport = glm::vec4(float(in.width), float(in.height), 1.0f / float(in.width), 1.0f / float(in.height));
  view.znear = in.camera.znear;
  view.zfar = in.camera.zfar;
  view.reversed_z = reversed_z ? 1u : 0u;
  view.frame_index = uint32_t(in.frame);
  view.time_s = in.time_s;
  view.tan_half_fovy = std::tan(glm::radians(in.camera.fovy_deg) * 0.5f);
  return view;
}

ResourceId upload_view_block(Device& dev, const ViewUniforms& v, ResourceId buffer) {
  if (buffer == kNoResource) buffer = dev.create_buffer("view", kViewBlockBytes);
  std::vector<uint8_t> block(kViewBlockBytes, 0);
  std::memcpy(block.data(), &v, sizeof v);
  dev.upload_buffer(buffer, 0, block.data(), block.size());
  return buffer;
}

RenderGraph::Handle Blackboard::get(const std::string& name) const {
  const RenderGraph::Handle h = find(name);
  TESSERA_CHECK(h >= 0, "'" + name + "' is published on the blackboard before a node reads it");
  return h;
}

TextureDesc FrameBuild::texture(const std::string& name, Format f, uint32_t samples) const {
  TextureDesc d;
  d.name = name;
  d.format = f;
  d.width = in.width;
  d.height = in.height;
  d.samples = samples;
  return d;
}

FrameBuild::History FrameBuild::history(const std::string& name, const TextureDesc& desc) {
  return history_.import(graph, name, desc, in.frame);
}

HistoryStore::~HistoryStore() {
  for (auto& [name, e] : entries_) {
    if (e.a != kNoResource) dev_.destroy(e.a);
    if (e.b != kNoResource) dev_.destroy(e.b);
  }
}

FrameBuild::History HistoryStore::import(RenderGraph& g, const std::string& name, const TextureDesc& desc, int frame) {
  Entry& e = entries_[name];
  auto same = [](const TextureDesc& x, const TextureDesc& y) {
    return x.format == y.format && x.width == y.width && x.height == y.height && x.mip_levels == y.mip_levels &&
           x.layers == y.layers && x.samples == y.samples && x.depth == y.depth && x.cube == y.cube;
  };
  bool valid = e.a != kNoResource && same(e.desc, desc) && e.written_frame == frame - 1;
  if (e.a == kNoResource || !same(e.desc, desc)) {
    if (e.a != kNoResource) dev_.destroy(e.a);
    if (e.b != kNoResource) dev_.destroy(e.b);
    e.a = e.b = kNoResource;
    // The pair is made (and cleared) before the graph can refuse the frame, so it is checked on its own.
    const uint64_t pair_bytes = 2 * texture_bytes(desc), limit = memory_limit_bytes();
    if (pair_bytes > limit) {
      char msg[320];
      std::snprintf(msg, sizeof msg, "history '%s' (two %ux%ux%u textures) needs %.2f GiB, more than the %.2f GiB of memory available "
                    "(lower --width/--height or the effect's resolution)", name.c_str(), desc.width, desc.height, desc.depth,
                    double(pair_bytes) / (1ull << 30), double(limit) / (1ull << 30));
      throw InputError(msg);
    }
    e.desc = desc;
    TextureDesc pd = desc, cd = desc;
    pd.name = name + ".previous";
    cd.name = name;
    e.a = dev_.create_texture(pd);
    e.b = dev_.create_texture(cd);
    valid = false;
  }
  // A history nobody wrote last frame reads as zero: the first frame is defined, not left over.
  if (!valid) dev_.clear_texture(e.a, glm::vec4(0.0f));
  e.written_frame = frame;
  FrameBuild::History h;
  h.previous = g.import_texture(name + ".previous", e.a);
  h.current = g.import_texture(name, e.b);
  g.count_in_estimate(h.previous);
  g.count_in_estimate(h.current);
  g.mark_output(h.current);
  h.valid = valid;
  return h;
}

void HistoryStore::swap() {
  for (auto& [name, e] : entries_) {
    std::swap(e.a, e.b);
    dev_.texture(e.a).set_name(name + ".previous");
    dev_.texture(e.b).set_name(name);
  }
}

namespace {
std::map<std::string, EffectFactory>& effect_registry() {
  static std::map<std::string, EffectFactory> r;
  return r;
}
}  // namespace

void register_effect(const std::string& name, EffectFactory f) { effect_registry()[name] = std::move(f); }

std::vector<std::string> effect_names() {
  std::vector<std::string> n;
  for (const auto& [k, v] : effect_registry()) n.push_back(k);
  return n;
}

std::unique_ptr<Effect> make_effect(const std::string& name) {
  auto it = effect_registry().find(name);
  if (it == effect_registry().end())
    throw InputError("--effects: unknown effect '" + name + "' (known: " + join(effect_names()) + ")");
  return it->second();
}

std::vector<std::unique_ptr<Effect>> make_effects(const std::string& list) {
  std::vector<std::unique_ptr<Effect>> out;
  std::set<std::string> seen;
  size_t start = 0;
  while (start <= list.size() && !list.empty()) {
    const size_t comma = list.find(',', start);
    const std::string name = list.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (name.empty()) throw InputError("--effects: empty name in '" + list + "'");
    if (!seen.insert(name).second) throw InputError("--effects: '" + name + "' is listed twice");
    out.push_back(make_effect(name));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (!seen.count("tonemap")) out.push_back(make_effect("tonemap"));
  return out;
}

FrameOptions resolve_frame_options(const Workload& w, const std::vector<std::unique_ptr<Effect>>& effects,
                                   const std::map<std::string, std::string>& sets) {
  std::map<std::string, std::string> plain;
  std::map<std::string, std::map<std::string, std::string>> scoped;
  for (const auto& [k, v] : sets) {
    const size_t dot = k.find('.');
    if (dot == std::string::npos) {
      plain[k] = v;
      continue;
    }
    const std::string effect = k.substr(0, dot);
    bool present = false;
    for (const auto& e : effects) present |= e->name() == effect;
    if (!present) {
      const std::vector<std::string> known = effect_names();
      if (std::find(known.begin(), known.end(), effect) == known.end())
        throw InputError("--set: '" + k + "' names no effect (effects: " + join(known) + "; workload options have no dot)");
      throw InputError("--set: '" + k + "' sets an option of effect '" + effect + "', which is not in --effects");
    }
    scoped[effect][k.substr(dot + 1)] = v;
  }
  FrameOptions out;
  out.workload = resolve_options(w, plain);
  for (const auto& e : effects)
    out.effects[e->name()] = resolve_option_values(e->options(), scoped[e->name()], "effect '" + e->name() + "'", e->name() + ".");
  return out;
}

std::vector<const FrameNode*> order_nodes(const std::vector<FrameNode>& nodes,
                                          const std::function<std::string(const std::string&)>& why_missing) {
  const size_t n = nodes.size();
  auto has = [](const std::vector<std::string>& v, const std::string& x) {
    return std::find(v.begin(), v.end(), x) != v.end();
  };
  auto reads = [&](const FrameNode& a, const std::string& x) { return has(a.reads, x) || has(a.optional_reads, x); };
  // Publishers of each name; two nodes that publish a name without reading it are alternatives.
  std::map<std::string, std::vector<size_t>> creators, modifiers;
  for (size_t i = 0; i < n; ++i)
    for (const std::string& w : nodes[i].writes) (reads(nodes[i], w) ? modifiers : creators)[w].push_back(i);
  for (const auto& [name, c] : creators)
    if (c.size() > 1)
      throw InputError("--effects: '" + nodes[c[0]].name + "' and '" + nodes[c[1]].name + "' both produce the frame's '" +
                       name + "'; choose one");
  for (size_t i = 0; i < n; ++i)
    for (const std::string& r : nodes[i].reads)
      if (!creators.count(r) && !modifiers.count(r)) {
        const std::string why = why_missing ? why_missing(r) : "";
        throw InputError("--effects: '" + nodes[i].name + "' reads '" + r + "', which nothing in this frame produces" +
                         (why.empty() ? "" : " (" + why + ")"));
      }
  // Edges: creators of x -> modifiers of x (in stage order) -> readers of x.
  std::vector<std::set<size_t>> after(n);  // after[a] = nodes that must follow a
  std::vector<int> indegree(n, 0);
  auto edge = [&](size_t a, size_t b) {
    if (a != b && after[a].insert(b).second) ++indegree[b];
  };
  for (const auto& [x, cs] : creators)
    for (size_t c : cs) {
      for (size_t m : modifiers[x]) edge(c, m);
      for (size_t i = 0; i < n; ++i)
        if (reads(nodes[i], x) && !has(nodes[i].writes, x)) edge(c, i);
    }
  for (auto& [x, ms] : modifiers) {
    std::vector<size_t> sorted = ms;
    std::stable_sort(sorted.begin(), sorted.end(), [&](size_t a, size_t b) { return nodes[a].stage < nodes[b].stage; });
    for (size_t k = 1; k < sorted.size(); ++k) edge(sorted[k - 1], sorted[k]);
    for (size_t m : sorted)
      for (size_t i = 0; i < n; ++i)
        if (reads(nodes[i], x) && !has(nodes[i].writes, x)) edge(m, i);
  }
  // Kahn's algorithm, taking the earliest stage (then declaration order) among the ready nodes.
  auto later = [&](size_t a, size_t b) {
    return nodes[a].stage != nodes[b].stage ? nodes[a].stage > nodes[b].stage : a > b;
  };
  std::priority_queue<size_t, std::vector<size_t>, decltype(later)> ready(later);
  for (size_t i = 0; i < n; ++i)
    if (indegree[i] == 0) ready.push(i);
  std::vector<const FrameNode*> order;
  while (!ready.empty()) {
    const size_t i = ready.top();
    ready.pop();
    order.push_back(&nodes[i]);
    for (size_t j : after[i])
      if (--indegree[j] == 0) ready.push(j);
  }
  if (order.size() != n) {
    std::vector<std::string> stuck;
    for (size_t i = 0; i < n; ++i)
      if (indegree[i] > 0) stuck.push_back(nodes[i].name);
    throw InputError("--effects: the frame cannot be ordered: " + join(stuck) + " depend on each other");
  }
  return order;
}

FrameRenderer::FrameRenderer(Workload& workload, std::vector<std::unique_ptr<Effect>> effects)
    : workload_(workload), effects_(std::move(effects)) {}

FrameRenderer::~FrameRenderer() = default;

void FrameRenderer::prepare(Device& dev, const Scene& scene) {
  scene_ = &scene;
  workload_.prepare(dev, scene);
  for (auto& e : effects_) e->prepare(dev, scene);
  history_ = std::make_unique<HistoryStore>(dev);
  view_buffer_ = dev.create_buffer("view", kViewBlockBytes);
}

FrameOutput FrameRenderer::render(Device& dev, const FrameInput& input, uint32_t reference_spp) {
  TESSERA_CHECK(scene_ && history_, "FrameRenderer::prepare before render");
  // The frame's depth convention decides its projection; every pass reads it from the view block.
  FrameInput in = input;
  const bool reversed = workload_.reversed_z();
  if (reversed)
    in.proj = make_projection(glm::radians(in.camera.fovy_deg), float(in.width) / float(in.height), in.camera.znear,
                              in.camera.zfar, true);
  ViewUniforms view = make_view_uniforms(in, reversed);
  if (have_prev_) view.prev_view_proj = prev_view_proj_;
  upload_view_block(dev, view, view_buffer_);

  // What the effects require decides what the workload adds for them (an optional read takes what is
  // there: gtao's multi-bounce albedo does not make the forward pre-pass write gbuffer.albedo_metallic,
  // ssr's required read does).
  std::set<std::string> wanted;
  for (const auto& e : effects_)
    for (const auto& r : e->reads()) wanted.insert(r);
  std::vector<FrameNode> nodes = workload_.frame_nodes(dev, in, wanted);
  for (auto& e : effects_) {
    FrameNode node;
    node.name = e->name();
    node.stage = e->stage();
    node.reads = e->reads();
    node.optional_reads = e->optional_reads();
    node.writes = e->writes();
    Effect* effect = e.get();
    node.build = [effect](FrameBuild& f) { effect->build(f); };
    nodes.push_back(std::move(node));
  }
  // What the frame's passes see as wanted: every node's reads, optional ones included (grade.merge asks
  // the tone map for its subpass that way); the workload's nodes above were chosen from required reads.
  for (const FrameNode& node : nodes) {
    for (const auto& r : node.reads) wanted.insert(r);
    for (const auto& r : node.optional_reads) wanted.insert(r);
  }
  const std::vector<const FrameNode*> order =
      order_nodes(nodes, [this](const std::string& name) { return workload_.why_missing(name); });
  order_.clear();
  for (const FrameNode* node : order) order_.push_back(node->name);

  RenderGraph g(dev);
  Blackboard board;
  FrameBuild build(dev, g, board, in, *scene_, view, view_buffer_, wanted, *history_);
  build.exposure = workload_.exposure();
  build.ambient = workload_.ambient();
  for (const FrameNode* node : order) {
    node->build(build);
    for (const std::string& w : node->writes)
      TESSERA_CHECK(board.has(w), "node '" + node->name + "' publishes '" + w + "' as it declares");
  }
  const RenderGraph::Handle hdr = board.get("hdr"), display = board.get("display");
  g.mark_output(hdr);
  g.mark_output(display);
  g.compile();
  g.execute();

  FrameOutput out;
  out.hdr = g.physical(hdr);
  out.display = g.physical(display);
  out.culled = g.culled();
  out.uses = g.uses();
  if (reference_spp > 0) {
    const ReferenceContext ctx{dev, g, board, in, *scene_, view, build.exposure, build.ambient};
    for (auto& e : effects_) {
      if (!e->has_reference()) continue;
      const auto t0 = std::chrono::steady_clock::now();
      std::optional<EffectReference> r = e->reference(ctx, reference_spp);
      if (!r) continue;
      r->host_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      out.references.push_back(std::move(*r));
    }
  }
  history_->swap();
  prev_view_proj_ = view.view_proj;
  have_prev_ = true;
  return out;
}

}  // namespace tessera
