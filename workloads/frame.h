// How a run turns a scene and camera/light flags into the input of each frame; shared by the command
// line, the benchmarks and the tests so they all render exactly the same frames.
#pragma once
#include <optional>

#include "workload.h"

namespace tessera {

struct ViewRequest {
  uint32_t width = 1280, height = 720;
  std::optional<glm::vec3> eye, target, up;  // explicit look-at camera when eye is set
  std::optional<float> fovy_deg, znear, zfar;
  std::optional<int> camera;                 // the scene's camera number
  int generated_lights = 0;
};

// Throws InputError on inconsistent requests (camera index out of range, far <= near, ...).
FrameInput make_frame_input(const Scene& scene, const SceneInstant& first, const ViewRequest& view, int frame,
                            float time_s);

}  // namespace tessera
