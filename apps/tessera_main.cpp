// tessera: the command line (see ../shared/contract.md). Exit codes: 0 success, 2 bad input, 3 internal error.
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "analysis/image_io.h"
#include "analysis/output_dir.h"
#include "analysis/report.h"
#include "arch/arch.h"
#include "sim/common.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/workload.h"

namespace tessera {
namespace {

struct RunArgs {
  std::string scene, workload = "forward", arch = "desktop-imr", out;
  uint32_t width = 1280, height = 720;
  int lights = 0, frames = 1, threads = 0;
  double fps = 30.0;
  std::string eye, target, up;
  std::optional<float> fovy, znear, zfar;
  std::optional<int> camera;
  std::vector<std::string> set;
};

glm::vec3 parse_vec3(const std::string& flag, const std::string& s) {
  glm::vec3 v;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%f,%f,%f%c", &v.x, &v.y, &v.z, &tail) != 3 || !std::isfinite(v.x) ||
      !std::isfinite(v.y) || !std::isfinite(v.z))
    throw InputError(flag + ": expected X,Y,Z with three finite numbers, got '" + s + "'");
  return v;
}

Scene load_scene(const std::string& path) { return path.empty() ? make_default_scene() : load_gltf(path); }

// Progress on a terminal, for runs longer than a second; silent otherwise.
struct Progress {
  bool tty = isatty(2) != 0;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  bool shown = false;
  int frame = 0, frames = 1;
  void operator()(const std::string& pass, const char* unit, size_t done, size_t total) {
    if (!tty) return;
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (s < 1.0) return;
    if (total) std::fprintf(stderr, "\r[%.1fs] frame %d/%d  pass %-12s %s %zu/%zu      ", s, frame + 1, frames, pass.c_str(), unit, done, total);
    else std::fprintf(stderr, "\r[%.1fs] frame %d/%d  pass %-12s %s %zu          ", s, frame + 1, frames, pass.c_str(), unit, done);
    shown = true;
  }
  void note(const char* what) {
    if (!tty) return;
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (s < 1.0) return;
    std::fprintf(stderr, "\r[%.1fs] %-60s", s, what);
    shown = true;
  }
  void finish() {
    if (shown) std::fprintf(stderr, "\n");
  }
};

// Captures every attachment each pass wrote, at its format's precision, while the textures still exist.
class TargetCapture final : public PipelineObserver {
 public:
  explicit TargetCapture(Device& dev) : dev_(dev) {}
  bool enabled = false;
  std::vector<std::pair<std::string, ExrImage>> images;
  void end_pass(const PassRecord& p) override {
    if (!enabled) return;
    for (size_t i = 0; i < p.attachments.size(); ++i) {
      const AttachmentDesc& a = p.attachments[i];
      const Texture& t = dev_.texture(a.texture);
      images.emplace_back(p.name + "." + a.name, to_exr(t));
    }
  }
  static ExrImage to_exr(const Texture& t) {
    ExrImage img;
    img.width = t.width();
    img.height = t.height();
    const size_t n = size_t(img.width) * img.height;
    const FormatInfo& fi = format_info(t.format());
    if (fi.has_depth || fi.has_stencil) {
      if (fi.has_depth) img.names.push_back("Z");
      if (fi.has_stencil) img.names.push_back("S");
      img.planes.assign(img.names.size(), std::vector<float>(n));
      tbb::parallel_for(uint32_t(0), img.height, [&](uint32_t y) {
        for (uint32_t x = 0; x < img.width; ++x) {
          const uint8_t* p = t.data(t.offset(0, 0, x, y, 0));
          size_t k = 0;
          if (fi.has_depth) img.planes[k++][size_t(y) * img.width + x] = decode_depth(t.format(), p);
          if (fi.has_stencil) img.planes[k][size_t(y) * img.width + x] = float(decode_stencil(t.format(), p));
        }
      });
      return img;
    }
    static const char* kNames[4] = {"R", "G", "B", "A"};
    const int channels = std::max<int>(1, fi.channels);
    for (int c = 0; c < channels; ++c) img.names.push_back(kNames[c]);
    img.planes.assign(channels, std::vector<float>(n));
    tbb::parallel_for(uint32_t(0), img.height, [&](uint32_t y) {
      for (uint32_t x = 0; x < img.width; ++x) {
        glm::vec4 v = t.load(0, 0, x, y, 0);
        for (int c = 0; c < channels; ++c) img.planes[c][size_t(y) * img.width + x] = v[c];
      }
    });
    return img;
  }
  static ExrPixel pixel_type(Format f) {
    switch (f) {
      case Format::R32F: case Format::RG32F: case Format::RGBA32F: case Format::D32F: case Format::D24S8: return ExrPixel::Float;
      default: return ExrPixel::Half;
    }
  }

 private:
  Device& dev_;
};

std::map<std::string, std::string> parse_sets(const std::vector<std::string>& sets) {
  std::map<std::string, std::string> m;
  for (const std::string& s : sets) {
    auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw InputError("--set: expected KEY=VALUE, got '" + s + "'");
    m[s.substr(0, eq)] = s.substr(eq + 1);
  }
  return m;
}

int cmd_run(const RunArgs& a) {
  if (a.width < 1 || a.width > 16384) throw InputError("--width: must be 1..16384, got " + std::to_string(a.width));
  if (a.height < 1 || a.height > 16384) throw InputError("--height: must be 1..16384, got " + std::to_string(a.height));
  if (a.frames < 1 || a.frames > 100000) throw InputError("--frames: must be 1..100000, got " + std::to_string(a.frames));
  if (a.lights < 0 || a.lights > 65536) throw InputError("--lights: must be 0..65536, got " + std::to_string(a.lights));
  if (a.threads < 0) throw InputError("--threads: must be >= 1");
  if (!(a.fps > 0.0) || !std::isfinite(a.fps)) throw InputError("--fps: must be a positive number");
  check_arch_name(a.arch);
  std::unique_ptr<tbb::global_control> threads;
  if (a.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, a.threads);

  std::unique_ptr<Workload> workload = make_workload(a.workload);
  std::map<std::string, std::string> options = resolve_options(*workload, parse_sets(a.set));
  workload->configure(options);

  const bool explicit_camera = !a.eye.empty() || !a.target.empty() || !a.up.empty();
  if (explicit_camera && a.camera) throw InputError("--camera: cannot be combined with --eye/--target/--up");
  ViewRequest view;
  view.width = a.width;
  view.height = a.height;
  view.generated_lights = a.lights;
  view.fovy_deg = a.fovy;
  view.znear = a.znear;
  view.zfar = a.zfar;
  view.camera = a.camera;
  if (explicit_camera) {
    if (a.eye.empty()) throw InputError("--eye: required with --target/--up");
    view.eye = parse_vec3("--eye", a.eye);
    view.target = a.target.empty() ? glm::vec3(0.0f) : parse_vec3("--target", a.target);
    view.up = a.up.empty() ? glm::vec3(0.0f, 1.0f, 0.0f) : parse_vec3("--up", a.up);
    if (glm::length(*view.eye - *view.target) <= 0.0f) throw InputError("--eye: must differ from --target");
    if (glm::length(glm::cross(*view.target - *view.eye, *view.up)) <= 0.0f)
      throw InputError("--up: must not be parallel to the view direction");
  }
  if (a.fovy && !(*a.fovy > 0.0f && *a.fovy < 180.0f)) throw InputError("--fovy: must be in (0, 180) degrees");
  if (a.znear && !(*a.znear > 0.0f)) throw InputError("--near: must be > 0");
  if (a.zfar && a.znear && !(*a.zfar > *a.znear)) throw InputError("--far: must be greater than --near");

  using Clock = std::chrono::steady_clock;
  auto ms_since = [](Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); };
  auto t_load = Clock::now();
  Scene scene = load_scene(a.scene);
  const double load_ms = ms_since(t_load);
  const SceneInstant first = scene.evaluate(0.0f);
  make_frame_input(scene, first, view, 0, 0.0f);  // checks the camera request before anything is written

  OutputDir out(a.out);
  Device dev;
  TargetCapture capture(dev);
  dev.set_observer(&capture);
  Progress progress;
  progress.frames = a.frames;
  dev.set_progress([&](const std::string& p, const char* unit, size_t d, size_t t) { progress(p, unit, d, t); });
  auto t_prepare = Clock::now();
  workload->prepare(dev, scene);
  const double prepare_ms = ms_since(t_prepare);
  auto t_render = Clock::now();

  nlohmann::json frames_json = nlohmann::json::array();
  nlohmann::json camera_json;
  nlohmann::json last_frame, last_passes, last_culled;
  std::vector<PassRecord> last_records;
  FrameOutput last_out;
  for (int f = 0; f < a.frames; ++f) {
    progress.frame = f;
    FrameInput in = make_frame_input(scene, first, view, f, float(f / a.fps));
    const CameraParams& cam = in.camera;
    auto v3 = [](const glm::vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
    camera_json = {{"eye", v3(cam.eye)}, {"target", v3(cam.target)}, {"up", v3(cam.up)},
                   {"fovy_deg", cam.fovy_deg}, {"near", cam.znear}, {"far", cam.zfar}};

    const bool last = f == a.frames - 1;
    capture.enabled = last;
    dev.clear_passes();
    FrameOutput fo = workload->render(dev, in);
    nlohmann::json passes = nlohmann::json::array();
    for (const PassRecord& p : dev.passes()) passes.push_back(pass_json(p));
    nlohmann::json fj = frame_json(dev.passes());
    if (a.frames > 1) {
      frames_json.push_back({{"frame", f}, {"time_s", in.time_s}, {"frame_counters", fj}, {"passes", passes},
                             {"culled_passes", culled_json(fo.culled)}});
      std::vector<uint8_t> px(size_t(a.width) * a.height * 4);
      const Texture& disp = dev.texture(fo.display);
      std::memcpy(px.data(), disp.data(0), px.size());
      char name[64];
      std::snprintf(name, sizeof name, "frames/%04d.png", f);
      write_png(out.file(name), a.width, a.height, px.data());
    }
    if (last) {
      last_frame = fj;
      last_passes = passes;
      last_culled = culled_json(fo.culled);
      last_records = dev.passes();
      last_out = fo;
    } else {
      dev.destroy(fo.hdr);
      dev.destroy(fo.display);
    }
  }
  const double render_ms = ms_since(t_render);
  auto t_write = Clock::now();
  progress.note("writing images and stats");

  // Images: temporary names are taken here, in order; the files are then encoded in parallel.
  std::vector<std::function<void()>> writes;
  {
    const Texture& hdr = dev.texture(last_out.hdr);
    const Texture& disp = dev.texture(last_out.display);
    TESSERA_CHECK(disp.format() == Format::RGBA8_SRGB && disp.texel_bytes() == 4, "display image is RGBA8_SRGB");
    writes.push_back([&hdr, path = out.file("frame.exr")] { write_exr(path, TargetCapture::to_exr(hdr), ExrPixel::Half); });
    writes.push_back([&disp, path = out.file("frame.png")] { write_png(path, disp.width(), disp.height(), disp.data(0)); });
  }
  for (const auto& [name, img] : capture.images) {
    ExrPixel type = ExrPixel::Half;
    for (const PassRecord& p : last_records)
      for (size_t i = 0; i < p.attachments.size(); ++i)
        if (p.name + "." + p.attachments[i].name == name && i < p.attachment_info.size())
          type = TargetCapture::pixel_type(p.attachment_info[i].format);
    writes.push_back([&img = img, type, path = out.file("targets/" + name + ".exr")] { write_exr(path, img, type); });
  }
  std::vector<uint32_t> overdraw(size_t(a.width) * a.height, 0);
  std::vector<ExrImage> counter_images;
  counter_images.reserve(last_records.size());
  for (const PassRecord& p : last_records) {
    if (p.kind != PassKind::Geometry || !p.pixels) continue;
    ExrImage& img = counter_images.emplace_back();
    img.width = p.pixels->width;
    img.height = p.pixels->height;
    img.names = {"rasterized", "depth_passed", "shaded"};
    const PixelCounts::Plane* src[3] = {&p.pixels->rasterized, &p.pixels->depth_passed, &p.pixels->shaded};
    for (auto* s : src) img.planes.emplace_back(s->begin(), s->end());
    writes.push_back([&img, path = out.file("counters/" + p.name + ".exr")] { write_exr(path, img, ExrPixel::Float); });
    if (p.pixels->shaded.size() == overdraw.size())
      for (size_t i = 0; i < overdraw.size(); ++i) overdraw[i] += p.pixels->shaded[i];
  }
  writes.push_back([&, path = out.file("overdraw.png")] {
    write_heatmap_png(path, a.width, a.height, overdraw.data(), "fragments shaded per pixel");
  });
  tbb::parallel_for(size_t(0), writes.size(), [&](size_t i) { writes[i](); });

  nlohmann::json stats;
  stats["tessera_version"] = kVersion;
  stats["scene"] = scene.name;
  stats["workload"] = a.workload;
  stats["arch"] = a.arch;
  stats["width"] = a.width;
  stats["height"] = a.height;
  stats["frames_rendered"] = a.frames;
  stats["frame"] = last_frame;
  stats["passes"] = last_passes;
  stats["culled_passes"] = last_culled;
  if (a.frames > 1) stats["frames"] = frames_json;
  stats["host_ms"] = {{"load", load_ms}, {"prepare", prepare_ms}, {"render", render_ms}, {"write", ms_since(t_write)}};
  out.write_text("stats.json", stats.dump(2) + "\n");

  nlohmann::json config;
  config["tessera_version"] = kVersion;
  config["scene"] = {{"name", scene.name}, {"source", scene.source}, {"triangles", scene.triangle_count()}};
  config["workload"] = {{"name", a.workload}, {"options", options}};
  config["arch"] = {{"name", a.arch}, {"note", "architecture models are not built yet; no architecture counters"}};
  config["run"] = {{"width", a.width}, {"height", a.height}, {"frames", a.frames}, {"fps", a.fps}, {"lights", a.lights},
                   {"threads", a.threads}};
  config["camera"] = camera_json;  // of the last frame
  out.write_text("config.json", config.dump(2) + "\n");
  out.commit();
  progress.finish();
  std::printf("tessera: %s on %s, %ux%u, %d frame(s): images and stats in %s (frame.png, frame.exr, stats.json, ...)\n",
              a.workload.c_str(), scene.name.c_str(), a.width, a.height, a.frames, a.out.c_str());
  return 0;
}

int cmd_workloads(bool verbose) {
  for (const std::string& n : workload_names()) {
    auto w = make_workload(n);
    std::printf("%-14s %s\n", n.c_str(), w->description().c_str());
    if (!verbose) continue;
    for (const OptionSpec& o : w->options()) {
      std::string allowed;
      for (const auto& v : o.allowed) allowed += (allowed.empty() ? "" : "|") + v;
      std::printf("    --set %s=%s  (default %s) %s\n", o.key.c_str(), allowed.empty() ? "VALUE" : allowed.c_str(),
                  o.default_value.c_str(), o.doc.c_str());
    }
  }
  return 0;
}

int cmd_scene_export(const std::string& scene_path, const std::string& out) {
  Scene s = load_scene(scene_path);
  export_glb(s, out);
  std::printf("tessera: scene '%s' (%zu triangles) written to %s\n", s.name.c_str(), s.triangle_count(), out.c_str());
  return 0;
}

int run_cli(int argc, char** argv) {
  CLI::App app{"Tessera: a cycle-approximate simulator of immediate-mode and tile-based GPUs"};
  app.require_subcommand(1);
  app.set_version_flag("--version", kVersion);

  RunArgs ra;
  CLI::App* run = app.add_subcommand("run", "render frames of a workload on a scene and write images and stats");
  run->add_option("--scene", ra.scene, "glTF 2.0 scene (.gltf or .glb); default: the embedded scene");
  run->add_option("--workload", ra.workload, "workload name (see `tessera workloads`)")->capture_default_str();
  run->add_option("--arch", ra.arch, "architecture preset")->capture_default_str();
  run->add_option("--width", ra.width, "image width in pixels")->capture_default_str();
  run->add_option("--height", ra.height, "image height in pixels")->capture_default_str();
  run->add_option("--lights", ra.lights, "generated point and spot lights added to the scene's")->capture_default_str();
  run->add_option("--frames", ra.frames, "frames to render (animations sampled at --fps)")->capture_default_str();
  run->add_option("--fps", ra.fps, "animation sampling rate")->capture_default_str();
  run->add_option("--threads", ra.threads, "worker threads (0 = all cores); results do not depend on it");
  run->add_option("--eye", ra.eye, "camera position X,Y,Z");
  run->add_option("--target", ra.target, "camera target X,Y,Z");
  run->add_option("--up", ra.up, "camera up vector X,Y,Z");
  run->add_option("--fovy", ra.fovy, "vertical field of view in degrees (default 60)");
  run->add_option("--near", ra.znear, "near plane distance");
  run->add_option("--far", ra.zfar, "far plane distance");
  run->add_option("--camera", ra.camera, "use the scene's camera number INDEX");
  run->add_option("--set", ra.set, "workload option KEY=VALUE (repeatable; see `tessera workloads --verbose`)");
  run->add_option("--out", ra.out, "output directory")->required();

  bool verbose = false;
  CLI::App* wl = app.add_subcommand("workloads", "list the workloads and their --set options");
  wl->add_flag("--verbose", verbose, "also list each workload's options");

  CLI::App* scene = app.add_subcommand("scene", "scene tools");
  scene->require_subcommand(1);
  std::string export_scene, export_out;
  CLI::App* exp = scene->add_subcommand("export", "write the scene as Tessera sees it as binary glTF");
  exp->add_option("--scene", export_scene, "glTF scene; default: the embedded scene");
  exp->add_option("--out", export_out, "output .glb file")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // One line, exit code 2.
    std::string msg = e.what();
    for (char& c : msg)
      if (c == '\n') c = ' ';
    std::fprintf(stderr, "tessera: %s (see --help)\n", msg.c_str());
    return 2;
  }
  if (*run) return cmd_run(ra);
  if (*wl) return cmd_workloads(verbose);
  if (*exp) return cmd_scene_export(export_scene, export_out);
  return 2;
}

}  // namespace
}  // namespace tessera

int main(int argc, char** argv) {
  try {
    return tessera::run_cli(argc, argv);
  } catch (const tessera::InputError& e) {
    std::fprintf(stderr, "tessera: %s\n", e.what());
    return 2;
  } catch (const tessera::InternalError& e) {
    std::fprintf(stderr, "tessera: internal error: %s\n", e.what());
    return 3;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "tessera: out of memory\n");
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tessera: internal error: %s\n", e.what());
    return 3;
  }
}
