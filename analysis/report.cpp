#include "report.h"

namespace tessera {

nlohmann::json counters_json(const Counters& c, uint64_t covered) {
  nlohmann::json j;
  j["vertices_fetched"] = c.vertices_fetched;
  j["vertices_shaded"] = c.vertices_shaded;
  j["primitives_in"] = c.primitives_in;
  j["primitives_culled"] = c.primitives_culled;
  j["primitives_clipped"] = c.primitives_clipped;
  j["primitives_rasterized"] = c.primitives_rasterized;
  j["fragments_rasterized"] = c.fragments_rasterized;
  j["fragments_depth_passed"] = c.fragments_depth_passed;
  j["fragments_shaded"] = c.fragments_shaded;
  j["helper_invocations"] = c.helper_invocations;
  j["quads"] = c.quads;
  j["texel_fetches"] = c.texel_fetches;
  j["blend_ops"] = c.blend_ops;
  j["covered_pixels"] = covered;
  j["overdraw"] = covered ? double(c.fragments_shaded) / double(covered) : 0.0;
  j["depth_complexity"] = covered ? double(c.fragments_rasterized) / double(covered) : 0.0;
  j["workgroups"] = c.workgroups;
  j["invocations"] = c.invocations;
  j["lights_evaluated"] = c.lights_evaluated;
  j["lights_per_pixel_mean"] = c.lit_fragments ? double(c.lights_evaluated) / double(c.lit_fragments) : 0.0;
  j["lights_per_pixel_max"] = c.lights_per_pixel_max;
  j["light_false_positive_share"] =
      c.lights_evaluated ? double(c.lights_zero_contribution) / double(c.lights_evaluated) : 0.0;
  j["lit_fragments"] = c.lit_fragments;
  j["light_volume_fragments"] = c.light_volume_fragments;
  j["buffer_bytes_read"] = c.buffer_bytes_read;
  j["buffer_bytes_written"] = c.buffer_bytes_written;
  j["texture_bytes_written"] = c.texture_bytes_written;
  // Only where volumes were marched, so stats without volumetric effects keep their keys.
  if (c.march_steps || c.early_exits || c.froxel_grid_bytes || c.noise_texture_bytes) {
    j["march_steps"] = c.march_steps;
    j["early_exits"] = c.early_exits;
    j["froxel_grid_bytes"] = c.froxel_grid_bytes;
    j["noise_texture_bytes"] = c.noise_texture_bytes;
  }
  // Only where the post chain sanitised, or where the tone map met NaN/Inf (an overflowing HDR target).
  if (c.nonfinite_checked || c.nonfinite_pixels) j["nonfinite_pixels"] = c.nonfinite_pixels;
  // Only where something traced, so stats of frames without screen-space tracing keep their bytes.
  if (c.rays) {
    j["rays"] = c.rays;
    j["ray_steps"] = c.ray_steps;
    j["ray_hits"] = c.ray_hits;
    j["ray_steps_per_ray"] = double(c.ray_steps) / double(c.rays);
    j["ray_hit_rate"] = double(c.ray_hits) / double(c.rays);
  }
  return j;
}

namespace {
// A light-volume pass evaluates one light per fragment and sums by blending after a base draw that
// shades each lit pixel once (and counts lit_fragments). When the pass holds only those draws, the
// lights at a pixel are its shaded fragments minus the base one; in a render pass merged with others
// the per-pixel maximum cannot be told apart and is reported as null.
struct VolumeLighting {
  bool volume = false, known = false;
  uint64_t max = 0;
};
VolumeLighting volume_lighting(const PassRecord& p) {
  VolumeLighting v;
  const Counters& c = p.counters;
  if (!c.light_volume_fragments) return v;
  v.volume = true;
  if (!p.pixels || c.fragments_shaded != c.lit_fragments + c.light_volume_fragments) return v;
  v.known = true;
  for (uint32_t n : p.pixels->shaded)
    if (n > 1) v.max = std::max<uint64_t>(v.max, n - 1);
  return v;
}
}  // namespace

nlohmann::json pass_json(const PassRecord& p) {
  nlohmann::json j = counters_json(p.counters, p.counters.covered_pixels);
  if (VolumeLighting v = volume_lighting(p); v.volume) {
    if (v.known) j["lights_per_pixel_max"] = std::max(v.max, p.counters.lights_per_pixel_max);
    else j["lights_per_pixel_max"] = nullptr;
  }
  j["name"] = p.name;
  j["kind"] = to_string(p.kind);
  j["draws"] = p.draws;
  j["dispatches"] = p.dispatches;
  j["host_ms"] = p.host_ms;
  nlohmann::json atts = nlohmann::json::array();
  for (size_t i = 0; i < p.attachments.size(); ++i) {
    const AttachmentDesc& a = p.attachments[i];
    nlohmann::json aj;
    aj["name"] = a.name;
    if (i < p.attachment_info.size()) {
      aj["format"] = format_info(p.attachment_info[i].format).name;
      aj["samples"] = p.attachment_info[i].samples;
    }
    aj["load"] = to_string(a.load);
    aj["store"] = to_string(a.store);
    aj["transient"] = a.transient;
    if (i < p.attachment_info.size() && !p.attachment_info[i].resolve_name.empty())
      aj["resolve_to"] = p.attachment_info[i].resolve_name;
    else
      aj["resolve_to"] = nullptr;
    atts.push_back(aj);
  }
  j["attachments"] = atts;
  return j;
}

nlohmann::json frame_json(const std::vector<PassRecord>& passes) {
  Counters sum, geometry;
  std::vector<uint8_t> covered;
  double host_ms = 0.0;
  uint64_t lit_fragments = 0;
  bool volume_max_known = true;
  uint64_t volume_max = 0;
  for (const PassRecord& p : passes) {
    sum += p.counters;
    host_ms += p.host_ms;
    lit_fragments += p.counters.lit_fragments;
    if (VolumeLighting v = volume_lighting(p); v.volume) {
      volume_max_known = volume_max_known && v.known;
      volume_max = std::max(volume_max, v.max);
    }
    if (p.kind != PassKind::Geometry || !p.pixels) continue;
    geometry += p.counters;
    if (covered.empty()) covered.assign(p.pixels->rasterized.size(), 0);
    if (covered.size() != p.pixels->rasterized.size()) continue;
    for (size_t i = 0; i < covered.size(); ++i) covered[i] |= p.pixels->rasterized[i] != 0;
  }
  uint64_t n = 0;
  for (uint8_t c : covered) n += c;
  nlohmann::json j = counters_json(sum, n);
  j["overdraw"] = n ? double(geometry.fragments_shaded) / double(n) : 0.0;
  j["depth_complexity"] = n ? double(geometry.fragments_rasterized) / double(n) : 0.0;
  j["lights_per_pixel_mean"] = lit_fragments ? double(sum.lights_evaluated) / double(lit_fragments) : 0.0;
  if (!volume_max_known) j["lights_per_pixel_max"] = nullptr;
  else j["lights_per_pixel_max"] = std::max(sum.lights_per_pixel_max, volume_max);
  j["host_ms"] = host_ms;
  return j;
}

nlohmann::json culled_json(const std::vector<RenderGraph::Culled>& culled) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& c : culled) a.push_back({{"name", c.name}, {"reason", c.reason}});
  return a;
}

}  // namespace tessera
