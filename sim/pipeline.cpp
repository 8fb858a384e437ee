#include "pipeline.h"

#include <algorithm>
#include <map>
#include <mutex>

#include "common.h"

namespace tessera {

namespace {
template <class T>
struct Registry {
  std::mutex mutex;
  std::map<std::string, const T*> by_name;
  void add(const T* s) {
    std::lock_guard<std::mutex> lock(mutex);
    auto [it, fresh] = by_name.emplace(s->name(), s);
    TESSERA_CHECK(fresh || it->second == s, std::string("two shaders registered as ") + s->name());
  }
  const T* find(const std::string& n) {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = by_name.find(n);
    return it == by_name.end() ? nullptr : it->second;
  }
};
Registry<VertexShader>& vs_registry() { static Registry<VertexShader> r; return r; }
Registry<FragmentShader>& fs_registry() { static Registry<FragmentShader> r; return r; }
Registry<ComputeShader>& cs_registry() { static Registry<ComputeShader> r; return r; }
}  // namespace

void register_shader(const VertexShader* s) { vs_registry().add(s); }
void register_shader(const FragmentShader* s) { fs_registry().add(s); }
void register_shader(const ComputeShader* s) { cs_registry().add(s); }
const VertexShader* find_vertex_shader(const std::string& n) { return vs_registry().find(n); }
const FragmentShader* find_fragment_shader(const std::string& n) { return fs_registry().find(n); }
const ComputeShader* find_compute_shader(const std::string& n) { return cs_registry().find(n); }

glm::vec4 FragmentQuad::input(int i, int lane) const {
  const Texture* t = input_attachments[i];
  uint32_t px = std::min(uint32_t(x + (lane & 1)), t->width() - 1);
  uint32_t py = std::min(uint32_t(y + (lane >> 1)), t->height() - 1);
  return t->load(0, 0, px, py, 0);
}

}  // namespace tessera
