// `tessera post IN.exr [--effects ...] [--arch ...] [--set ...] --out DIR`: the post chain on an
// existing linear EXR, costed like a frame (workloads/post/image_input.h).
#include "cmd_post.h"

#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "analysis/output_dir.h"
#include "arch/config.h"
#include "run_report.h"
#include "sim/common.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/post/image_input.h"

namespace tessera {

void add_post_command(CLI::App& app, PostArgs& a) {
  a.cmd = app.add_subcommand("post", "run the post chain (bloom, exposure, tone map, grade, dof) on an existing linear EXR");
  a.cmd->add_option("input", a.input, "linear EXR with R, G, B (A and Z, the view distance, optional)")->required();
  a.cmd->add_option("--effects", a.effects, "post effects, comma-separated (see `tessera effects`); tonemap is always in");
  a.cmd->add_option("--arch", a.arch, "architecture preset or .toml file, or a comma-separated list")->capture_default_str();
  a.cmd->add_option("--set", a.set, "effect option EFFECT.KEY=VALUE (repeatable)");
  a.cmd->add_option("--frames", a.frames, "frames (auto-exposure adapts across them)")->capture_default_str();
  a.cmd->add_option("--fps", a.fps, "frame rate for the adaptation")->capture_default_str();
  a.cmd->add_option("--fovy", a.fovy, "vertical field of view in degrees of the camera that made the image (dof's focal length)")
      ->capture_default_str();
  a.cmd->add_option("--threads", a.threads, "worker threads (0 = all cores); results do not depend on it");
  a.cmd->add_option("--out", a.out, "output directory")->required();
}

int cmd_post(const PostArgs& a) {
  if (a.frames < 1 || a.frames > 100000) throw InputError("--frames: must be 1..100000, got " + std::to_string(a.frames));
  if (!(a.fps > 0.0) || !std::isfinite(a.fps)) throw InputError("--fps: must be a positive number");
  if (!(a.fovy > 0.0f && a.fovy < 180.0f)) throw InputError("--fovy: must be in (0, 180) degrees");
  if (a.threads < 0) throw InputError("--threads: must be >= 1");
  std::vector<ArchConfig> archs = load_arch_list(a.arch);
  std::unique_ptr<tbb::global_control> threads;
  if (a.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, a.threads);
  std::vector<std::unique_ptr<Effect>> effects = make_effects(a.effects);
  for (const auto& e : effects)
    if (e->name() == "motion-blur")
      throw InputError("--effects: 'motion-blur' needs per-pixel motion, which an EXR does not carry (tessera post)");
  std::map<std::string, std::string> sets;
  for (const std::string& s : a.set) {
    const size_t eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw InputError("--set: expected KEY=VALUE, got '" + s + "'");
    sets[s.substr(0, eq)] = s.substr(eq + 1);
  }
  PostImage img = read_post_image(a.input);
  const FrameInput first = post_frame_input(img, a.fovy);
  ImageInputWorkload workload(std::move(img));
  const FrameOptions options = resolve_frame_options(workload, effects, sets);
  for (auto& e : effects) e->configure(options.effects.at(e->name()));
  Device dev;
  FrameRenderer frame(workload, std::move(effects));
  Scene scene;
  scene.name = std::filesystem::path(a.input).stem().string();
  scene.source = a.input;
  // Node order and inputs are checked before anything is written: render a first frame into nothing.
  OutputDir out(a.out);
  RunInfo info;
  info.scene_name = scene.name;
  info.scene_source = scene.source;
  info.workload = "post";
  for (const auto& e : frame.effects()) info.effects.push_back({e->name(), options.effects.at(e->name())});
  info.arch = a.arch;
  info.width = first.width;
  info.height = first.height;
  info.frames = a.frames;
  info.fps = a.fps;
  info.threads = a.threads;
  RunReport report(dev, out, info);
  for (const ArchConfig& arch : archs) report.add_architecture(arch);
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  frame.prepare(dev, scene);
  for (int f = 0; f < a.frames; ++f) {
    FrameInput in = first;
    in.frame = f;
    in.time_s = float(f / a.fps);
    report.begin_frame(f);
    FrameOutput fo = frame.render(dev, in);
    report.end_frame(f, in.time_s, fo, in.camera);
  }
  report.add_host_ms("render", std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  report.write();
  std::printf("tessera: post chain on %s, %ux%u, %d frame(s): images and stats in %s\n", a.input.c_str(), first.width,
              first.height, a.frames, a.out.c_str());
  return 0;
}

}  // namespace tessera
