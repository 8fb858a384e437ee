#include "frame.h"

#include <glm/gtc/matrix_transform.hpp>

#include "sim/common.h"

namespace tessera {

FrameInput make_frame_input(const Scene& scene, const SceneInstant& first, const ViewRequest& v, int frame, float time_s) {
  FrameInput in;
  in.frame = frame;
  in.time_s = time_s;
  in.width = v.width;
  in.height = v.height;
  in.scene = scene.evaluate(time_s);
  CameraParams cam;
  if (v.eye) {
    cam.eye = *v.eye;
    cam.target = v.target.value_or(glm::vec3(0.0f));
    cam.up = v.up.value_or(glm::vec3(0.0f, 1.0f, 0.0f));
    cam.fovy_deg = v.fovy_deg.value_or(60.0f);
    cam.znear = v.znear.value_or(0.1f);
    cam.zfar = v.zfar.value_or(1000.0f);
  } else if (v.camera) {
    if (*v.camera < 0 || size_t(*v.camera) >= in.scene.cameras.size())
      throw InputError("--camera: scene '" + scene.name + "' has " + std::to_string(in.scene.cameras.size()) +
                       " cameras, index " + std::to_string(*v.camera) + " is out of range");
    const WorldCamera& wc = in.scene.cameras[*v.camera];
    cam.eye = glm::vec3(wc.world[3]);
    cam.target = cam.eye - glm::normalize(glm::vec3(wc.world[2]));
    cam.up = glm::normalize(glm::vec3(wc.world[1]));
    cam.fovy_deg = v.fovy_deg.value_or(glm::degrees(wc.camera.yfov_rad));
    cam.znear = v.znear.value_or(wc.camera.znear);
    cam.zfar = v.zfar.value_or(wc.camera.zfar > 0.0f ? wc.camera.zfar : wc.camera.znear * 1e5f);
  } else {
    // Framed on the first frame's bounds, so an animated scene does not move the camera.
    cam = frame_bounds(first.bounds_min, first.bounds_max, v.fovy_deg.value_or(60.0f));
    if (v.znear) cam.znear = *v.znear;
    if (v.zfar) cam.zfar = *v.zfar;
  }
  if (!(cam.zfar > cam.znear)) throw InputError("--far: must be greater than --near");
  in.camera = cam;
  in.view = glm::lookAt(cam.eye, cam.target, cam.up);
  in.proj = glm::perspectiveRH_ZO(glm::radians(cam.fovy_deg), float(v.width) / float(v.height), cam.znear, cam.zfar);
  in.lights = in.scene.lights;
  std::vector<WorldLight> gen = generate_lights(first.bounds_min, first.bounds_max, v.generated_lights);
  in.lights.insert(in.lights.end(), gen.begin(), gen.end());
  if (in.lights.empty()) {
    // A scene without lights gets a documented default: a white directional light from above the eye.
    WorldLight sun;
    sun.light.name = "default_directional";
    sun.light.type = LightType::Directional;
    sun.light.intensity = 3.0f;
    glm::vec3 d = cam.target - cam.eye;
    sun.direction = glm::normalize(d + glm::vec3(0.0f, -0.5f, 0.0f) * glm::length(d));
    in.lights.push_back(sun);
  }
  return in;
}

}  // namespace tessera
