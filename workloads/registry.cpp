#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "sim/common.h"
#include "workload.h"

namespace tessera {

namespace {
std::map<std::string, WorkloadFactory>& registry() {
  static std::map<std::string, WorkloadFactory> r;
  return r;
}
std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}
}  // namespace

void register_workload(const std::string& name, WorkloadFactory f) { registry()[name] = std::move(f); }

std::vector<std::string> workload_names() {
  std::vector<std::string> n;
  for (const auto& [k, v] : registry()) n.push_back(k);
  return n;
}

std::unique_ptr<Workload> make_workload(const std::string& name) {
  auto it = registry().find(name);
  if (it == registry().end())
    throw InputError("--workload: unknown workload '" + name + "' (known: " + join(workload_names()) + ")");
  return it->second();
}

std::map<std::string, std::string> resolve_option_values(const std::vector<OptionSpec>& opts,
                                                         const std::map<std::string, std::string>& set,
                                                         const std::string& owner, const std::string& prefix) {
  std::map<std::string, std::string> out;
  std::vector<std::string> keys;
  for (const auto& o : opts) {
    out[o.key] = o.default_value;
    keys.push_back(prefix + o.key);
  }
  for (const auto& [k, v] : set) {
    const std::string& key = k;  // clang 14 cannot capture structured bindings (the fuzz build uses it)
    auto it = std::find_if(opts.begin(), opts.end(), [&](const OptionSpec& o) { return o.key == key; });
    if (it == opts.end())
      throw InputError("--set: " + owner + " has no option '" + prefix + k + "' (valid: " +
                       (keys.empty() ? std::string("none") : join(keys)) + ")");
    if (!it->allowed.empty() && std::find(it->allowed.begin(), it->allowed.end(), v) == it->allowed.end())
      throw InputError("--set: bad value '" + v + "' for " + prefix + k + " (valid: " + join(it->allowed) + ")");
    out[k] = v;
  }
  return out;
}

std::map<std::string, std::string> resolve_options(const Workload& w, const std::map<std::string, std::string>& set) {
  return resolve_option_values(w.options(), set, "workload '" + w.name() + "'", "");
}

float parse_number(const std::string& s, const std::string& key, bool allow_zero) {
  char* end = nullptr;
  float v = std::strtof(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0' || !std::isfinite(v) || v < 0.0f || (!allow_zero && v == 0.0f))
    throw InputError("--set: bad value '" + s + "' for " + key + " (a " + (allow_zero ? "non-negative" : "positive") +
                     " number)");
  return v;
}

uint32_t parse_count(const std::string& s, const std::string& key, uint32_t lo, uint32_t hi) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (end == s.c_str() || *end != '\0' || v < long(lo) || v > long(hi))
    throw InputError("--set: bad value '" + s + "' for " + key + " (an integer in " + std::to_string(lo) + ".." +
                     std::to_string(hi) + ")");
  return uint32_t(v);
}

CameraParams frame_bounds(const glm::vec3& lo, const glm::vec3& hi, float fovy_deg) {
  CameraParams c;
  glm::vec3 centre = (lo + hi) * 0.5f;
  float r = glm::length(hi - lo) * 0.5f;
  if (!(r > 0.0f) || !std::isfinite(r)) r = 1.0f;
  c.fovy_deg = fovy_deg;
  c.target = centre;
  c.eye = centre + glm::vec3(0.0f, 0.0f, r / std::tan(glm::radians(fovy_deg) * 0.5f) * 1.1f);
  c.znear = r * 0.01f;
  c.zfar = r * 10.0f;
  return c;
}

std::vector<WorldLight> generate_lights(const glm::vec3& lo, const glm::vec3& hi, int count) {
  std::vector<WorldLight> out;
  const glm::vec3 ext = glm::max(hi - lo, glm::vec3(1e-6f));
  const float diag = glm::length(ext);
  // Halton (2, 3, 5) points: well spread, deterministic, no RNG state.
  auto halton = [](uint32_t i, uint32_t b) {
    float f = 1.0f, r = 0.0f;
    for (; i > 0; i /= b) {
      f /= float(b);
      r += f * float(i % b);
    }
    return r;
  };
  for (int i = 0; i < count; ++i) {
    WorldLight wl;
    Light& l = wl.light;
    l.name = "generated_" + std::to_string(i);
    l.type = (i % 2 == 0) ? LightType::Point : LightType::Spot;
    wl.position = lo + ext * glm::vec3(halton(uint32_t(i) + 1, 2), halton(uint32_t(i) + 1, 3), halton(uint32_t(i) + 1, 5));
    wl.direction = glm::vec3(0.0f, -1.0f, 0.0f);
    l.range = 0.25f * diag;
    // Intensity (cd) so that the light gives about 0.5 of unit irradiance at a quarter of its range.
    l.intensity = 0.5f * (0.25f * l.range) * (0.25f * l.range);
    float hue = float(i) * 0.618034f;
    hue -= std::floor(hue);
    glm::vec3 c = glm::clamp(glm::abs(glm::fract(glm::vec3(hue) + glm::vec3(0.0f, 2.0f / 3.0f, 1.0f / 3.0f)) * 6.0f - 3.0f) - 1.0f,
                             0.0f, 1.0f);
    l.color = glm::mix(glm::vec3(1.0f), c, 0.5f);
    l.inner_cone_rad = 0.4f;
    l.outer_cone_rad = 0.7f;
    out.push_back(wl);
  }
  return out;
}

}  // namespace tessera
