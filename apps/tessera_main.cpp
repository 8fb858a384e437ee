// tessera: the command line (see ../shared/contract.md). Exit codes: 0 success, 2 bad input, 3 internal error.
#include <tbb/global_control.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <functional>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string_view>

#include "analysis/output_dir.h"
#include "arch/config.h"
#include "cmd_arch.h"
#include "sim/common.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/volume/volume_common.h"
#include "workloads/workload.h"
#include "cmd_trace.h"
#include "cmd_post.h"
#include "cmd_recost.h"
#include "cmd_report.h"
#include "traces/events.h"
#include "run_report.h"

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
  std::vector<std::string> arch_set;  // --arch-set KEY=VALUE, applied to every architecture
  std::string effects;  // --effects, comma-separated
  std::string media;    // --media FILE.toml | none; empty: the scene's own (the default scene has some)
  bool reference = false;
  bool allow_outside_files = false;  // scene URIs may leave the scene's folder
  std::string record;  // trace file to write, empty: none
  std::string fidelity;       // --fidelity, empty: the presets'
  std::string record_events;  // --record-events FILE.tsev, empty: none
  std::string outputs = "default";  // --outputs minimal|default
};

glm::vec3 parse_vec3(const std::string& flag, const std::string& s) {
  glm::vec3 v;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%f,%f,%f%c", &v.x, &v.y, &v.z, &tail) != 3 || !std::isfinite(v.x) ||
      !std::isfinite(v.y) || !std::isfinite(v.z))
    throw InputError(flag + ": expected X,Y,Z with three finite numbers, got '" + s + "'");
  return v;
}

Scene load_scene(const std::string& path, bool allow_outside_files) {
  return path.empty() ? make_default_scene() : load_gltf(path, GltfOptions{allow_outside_files});
}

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
  if (a.outputs != "minimal" && a.outputs != "default")
    throw InputError("--outputs: expected minimal or default, got '" + a.outputs + "'");
  // --arch takes a comma-separated list: one functional run, costed on every architecture.
  const std::vector<ArchSet> arch_sets = parse_arch_sets(a.arch_set);
  std::vector<ArchConfig> archs = load_arch_list(a.arch);
  for (ArchConfig& arch : archs) apply_arch_sets(arch, arch_sets);
  apply_fidelity(archs, a.fidelity);
  if (!a.record_events.empty()) {
    // Checked before anything renders: the file itself is written last, to a temporary name.
    const std::filesystem::path dir = std::filesystem::absolute(a.record_events).parent_path();
    if (!std::filesystem::is_directory(dir))
      throw InputError("--record-events: folder '" + dir.string() + "' of '" + a.record_events + "' does not exist");
  }
  std::unique_ptr<tbb::global_control> threads;
  if (a.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, a.threads);

  std::unique_ptr<Workload> workload = make_workload(a.workload);
  std::vector<std::unique_ptr<Effect>> effects = make_effects(a.effects);
  std::map<std::string, std::string> sets = parse_sets(a.set);
  // --reference: the ground truth of every effect that has one, at reference.spp samples per pixel.
  uint32_t reference_spp = 0;
  if (a.reference) {
    bool any = false;
    for (const auto& e : effects) any |= e->has_reference();
    if (!any)
      throw InputError("--reference: none of the frame's effects has a ray-traced reference (the AO effects ssao, gtao "
                       "and hbao do)");
    reference_spp = 256;
  }
  if (auto it = sets.find("reference.spp"); it != sets.end()) {
    if (!a.reference) throw InputError("--set reference.spp: needs --reference");
    reference_spp = parse_count(it->second, "reference.spp", 1, 65536);
    sets.erase(it);
  }
  // Participating media reach only the volumetric effects (raymarch, froxels, clouds): a frame without
  // them renders as before whatever the media. The embedded default scene brings its own media (fog, a
  // smoke column, a cloud layer); --media FILE replaces them, --media none removes them.
  {
    auto media = std::make_shared<Media>();
    media->source = "none";
    if (a.media != "none") {
      if (!a.media.empty()) *media = load_media_file(a.media);
      else if (a.scene.empty()) *media = default_media();
    }
    set_frame_media(effects, media);
  }
  const FrameOptions options = resolve_frame_options(*workload, effects, sets);
  workload->configure(options.workload);
  for (auto& e : effects) e->configure(options.effects.at(e->name()));
  Device dev;  // before the frame renderer, whose history textures it holds
  FrameRenderer frame(*workload, std::move(effects));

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
  Scene scene = load_scene(a.scene, a.allow_outside_files);
  const double load_ms = ms_since(t_load);
  const SceneInstant first = scene.evaluate(0.0f);
  make_frame_input(scene, first, view, 0, 0.0f);  // checks the camera request before anything is written

  if (!a.record.empty()) {
    // --out is replaced as a whole when the run commits: a trace written inside it would be deleted.
    const std::filesystem::path rec = std::filesystem::absolute(a.record).lexically_normal();
    const std::filesystem::path dir = std::filesystem::absolute(a.out).lexically_normal();
    const auto mismatch = std::mismatch(dir.begin(), dir.end(), rec.begin(), rec.end());
    if (mismatch.first == dir.end() || (std::next(mismatch.first) == dir.end() && mismatch.first->empty()))
      throw InputError("--record '" + a.record + "' is inside --out '" + a.out + "', which each run replaces; record it elsewhere");
  }
  OutputDir out(a.out);
  RunInfo info;
  info.scene_name = scene.name;
  info.scene_source = scene.source;
  info.scene_triangles = scene.triangle_count();
  info.workload = a.workload;
  info.options = options.workload;
  for (const auto& e : frame.effects()) info.effects.push_back({e->name(), options.effects.at(e->name())});
  info.reference_spp = reference_spp;
  info.arch = a.arch;
  info.width = a.width;
  info.height = a.height;
  info.frames = a.frames;
  info.fps = a.fps;
  info.lights = a.lights;
  info.threads = a.threads;
  info.minimal_outputs = a.outputs == "minimal";
  RunReport report(dev, out, info);
  for (const ArchConfig& arch : archs) report.add_architecture(arch);
  report.add_host_ms("load", load_ms);
  std::unique_ptr<RunRecording> recording;
  if (!a.record.empty()) recording = std::make_unique<RunRecording>(a.record, dev);
  std::unique_ptr<trace::EventRecorder> events;
  if (!a.record_events.empty()) {
    events = std::make_unique<trace::EventRecorder>(dev);
    // The shader buffer reads are recorded whatever this run's fidelities: the fast fidelity costs them
    // by their per-quad lines too, so a re-cost on another architecture (no fast inputs for its grid)
    // replays them at either fidelity.
    report.set_event_recorder(events.get());
  }
  Progress progress;
  progress.frames = a.frames;
  dev.set_progress([&](const std::string& p, const char* unit, size_t d, size_t t) { progress(p, unit, d, t); });
  auto t_prepare = Clock::now();
  frame.prepare(dev, scene);
  report.add_host_ms("prepare", ms_since(t_prepare));
  auto t_render = Clock::now();
  for (int f = 0; f < a.frames; ++f) {
    progress.frame = f;
    FrameInput in = make_frame_input(scene, first, view, f, float(f / a.fps));
    if (recording) recording->frame_begin(f, in.time_s, in.camera);
    report.begin_frame(f);
    FrameOutput fo = frame.render(dev, in, f == a.frames - 1 ? reference_spp : 0);
    if (recording) recording->frame_end(f, fo);
    report.end_frame(f, in.time_s, fo, in.camera);
  }
  report.add_host_ms("render", ms_since(t_render));
  if (recording) {
    auto t_trace = Clock::now();
    recording->finish(info);
    report.add_host_ms("record_finish", ms_since(t_trace));
  }
  progress.note("writing images and stats");
  report.write();
  if (recording) recording->commit();
  if (events) {
    auto t_events = Clock::now();
    events->write(a.record_events, events_meta(info, a.arch_set, a.fidelity));
    std::fprintf(stderr, "tessera: model events in %s (%.1f ms to write)\n", a.record_events.c_str(), ms_since(t_events));
  }
  progress.finish();
  std::printf("tessera: %s on %s, %ux%u, %d frame(s): images and stats in %s (frame.png, frame.exr, stats.json, ...)\n",
              a.workload.c_str(), scene.name.c_str(), a.width, a.height, a.frames, a.out.c_str());
  std::printf("%s\n", report.skipped_line().c_str());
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

int cmd_effects(bool verbose) {
  auto list = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
    return s.empty() ? std::string("-") : s;
  };
  for (const std::string& n : effect_names()) {
    auto e = make_effect(n);
    std::printf("%-14s %s\n", n.c_str(), e->description().c_str());
    if (!verbose) continue;
    std::printf("    stage: %s; reads: %s", to_string(e->stage()), list(e->reads()).c_str());
    if (!e->optional_reads().empty()) std::printf(" (when present: %s)", list(e->optional_reads()).c_str());
    std::printf("; writes: %s%s\n", list(e->writes()).c_str(), e->has_reference() ? "; ray-traced reference" : "");
    for (const OptionSpec& o : e->options()) {
      std::string allowed;
      for (const auto& v : o.allowed) allowed += (allowed.empty() ? "" : "|") + v;
      std::printf("    --set %s.%s=%s  (default %s) %s\n", n.c_str(), o.key.c_str(), allowed.empty() ? "VALUE" : allowed.c_str(),
                  o.default_value.c_str(), o.doc.c_str());
    }
  }
  return 0;
}

int cmd_scene_export(const std::string& scene_path, const std::string& out, bool allow_outside_files) {
  Scene s = load_scene(scene_path, allow_outside_files);
  export_glb(s, out);
  std::printf("tessera: scene '%s' (%zu triangles) written to %s\n", s.name.c_str(), s.triangle_count(), out.c_str());
  return 0;
}

int run_cli(int argc, char** argv) {
  CLI::App app{"Tessera: a cycle-approximate simulator of immediate-mode and tile-based GPUs"};
  app.require_subcommand(1);
  app.set_version_flag("--version", kVersion);

  // CLI11 makes every option's strings, validators and callbacks as it is added: for all the commands'
  // options, about a millisecond of every process's start-up (docs/fidelity.md, "Process start-up"). So
  // only the command named first on the command line gets its options; the others are added bare, so that
  // their names still parse as commands. With no known command first (`tessera --help`, a typo, no
  // argument) every command is built in full, so the help and the error messages are those of before;
  // with --version first none is (CLI11 answers it as soon as it reads it).
  static constexpr std::string_view kCommands[] = {"run",    "workloads", "effects", "arch",   "scene", "replay",
                                                   "trace",  "recost",    "post",    "report", "sweep"};
  const std::string_view first = argc > 1 ? argv[1] : "";
  const bool first_known = std::find(std::begin(kCommands), std::end(kCommands), first) != std::end(kCommands);
  auto wanted = [&](std::initializer_list<std::string_view> names) {
    if (first == "--version") return false;
    return !first_known || std::find(names.begin(), names.end(), first) != names.end();
  };
  auto bare = [&](std::initializer_list<std::string_view> names) {
    for (std::string_view n : names) app.add_subcommand(std::string(n));
  };

  RunArgs ra;
  CLI::App* run = nullptr;
  if (wanted({"run"})) {
    run = app.add_subcommand("run", "render frames of a workload on a scene and write images and stats");
    run->add_option("--scene", ra.scene, "glTF 2.0 scene (.gltf or .glb); default: the embedded scene");
    run->add_option("--workload", ra.workload, "workload name (see `tessera workloads`)")->capture_default_str();
    run->add_option("--arch", ra.arch, "architecture preset or .toml file, or a comma-separated list of them (see `tessera arch list`)")
        ->capture_default_str();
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
    run->add_option("--set", ra.set,
                    "option KEY=VALUE (repeatable): workload options by plain name (see `tessera workloads --verbose`), "
                    "effect options as EFFECT.KEY (see `tessera effects --verbose`), reference.spp with --reference");
    run->add_option("--arch-set", ra.arch_set,
                    "architecture parameter KEY=VALUE (repeatable), applied to every --arch, checked like a TOML key "
                    "(see `tessera arch show PRESET`); recorded in config.json");
    run->add_option("--effects", ra.effects,
                    "effects added to the frame, comma-separated, in any order (see `tessera effects`); tonemap is always in");
    run->add_option("--media", ra.media,
                    "participating media FILE.toml (fog, volumes, clouds; see docs/volumetrics.md) or none; default: the "
                    "scene's own (the embedded scene has fog, smoke and clouds); used by the volumetric effects only");
    run->add_flag("--reference", ra.reference,
                  "also ray-trace the ground truth of every effect that has one (reference/<effect>.exr, "
                  "error_vs_reference in its pass's stats); samples per pixel: --set reference.spp=N (default 256; ssr traces "
                  "its own rays, ssgi takes --set ssgi.reference_spp=N)");
    run->add_option("--outputs", ra.outputs,
                    "minimal: stats.json, config.json and the frame images (frame.exr, frame.png, frames/, reference/) only; "
                    "default: also targets/, counters/, overdraw.png, dram.svg, timeline.json, tiles.json")
        ->capture_default_str();
    run->add_option("--out", ra.out, "output directory")->required();
    run->add_flag("--allow-outside-files", ra.allow_outside_files,
                  "let the scene's buffer and image URIs leave its folder (absolute or ../ paths)");
    run->add_option("--record", ra.record, "also record the command stream to FILE.tstrace (see `tessera replay`)");
    run->add_option("--fidelity", ra.fidelity, "model fidelity fast|detailed|sampled, overriding the presets' model.fidelity");
    run->add_option("--record-events", ra.record_events,
                    "also record what the architecture models consume to FILE.tsev (see `tessera recost`)");
  } else {
    bare({"run"});
  }

  bool verbose = false;
  CLI::App* wl = nullptr;
  if (wanted({"workloads"})) {
    wl = app.add_subcommand("workloads", "list the workloads and their --set options");
    wl->add_flag("--verbose", verbose, "also list each workload's options");
  } else {
    bare({"workloads"});
  }
  bool effects_verbose = false;
  CLI::App* fx = nullptr;
  if (wanted({"effects"})) {
    fx = app.add_subcommand("effects", "list the effects, their options and what they read and write");
    fx->add_flag("--verbose", effects_verbose, "also list each effect's options, inputs and outputs");
  } else {
    bare({"effects"});
  }

  ArchCommands arch_cmds;
  if (wanted({"arch"})) add_arch_commands(app, arch_cmds);
  else bare({"arch"});

  std::string export_scene, export_out;
  bool export_allow_outside = false;
  CLI::App* exp = nullptr;
  if (wanted({"scene"})) {
    CLI::App* scene = app.add_subcommand("scene", "scene tools");
    scene->require_subcommand(1);
    exp = scene->add_subcommand("export", "write the scene as Tessera sees it as binary glTF");
    exp->add_option("--scene", export_scene, "glTF scene; default: the embedded scene");
    exp->add_option("--out", export_out, "output .glb file")->required();
    exp->add_flag("--allow-outside-files", export_allow_outside,
                  "let the scene's buffer and image URIs leave its folder (absolute or ../ paths)");
  } else {
    bare({"scene"});
  }

  if (wanted({"replay", "trace"})) add_trace_commands(app);
  else bare({"replay", "trace"});
  if (wanted({"recost"})) add_recost_command(app);
  else bare({"recost"});
  PostArgs post_args;
  if (wanted({"post"})) add_post_command(app, post_args);
  else bare({"post"});
  ReportArgs report_args;
  SweepArgs sweep_args;
  if (wanted({"report", "sweep"})) add_report_commands(app, report_args, sweep_args);
  else bare({"report", "sweep"});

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
  if (run && *run) return cmd_run(ra);
  if (wl && *wl) return cmd_workloads(verbose);
  if (fx && *fx) return cmd_effects(effects_verbose);
  int arch_exit = 0;
  if (run_arch_commands(arch_cmds, arch_exit)) return arch_exit;
  if (exp && *exp) return cmd_scene_export(export_scene, export_out, export_allow_outside);
  if (std::optional<int> rc = run_trace_commands()) return *rc;
  if (std::optional<int> rc = run_recost_command()) return *rc;
  if (post_args.cmd && *post_args.cmd) return cmd_post(post_args);
  if (report_args.cmd && *report_args.cmd) return cmd_report(report_args);
  if (sweep_args.cmd && *sweep_args.cmd) return cmd_sweep(sweep_args);
  return 2;
}

}  // namespace
}  // namespace tessera

int main(int argc, char** argv) {
  tessera::install_interrupt_cleanup();  // before any worker thread, so they inherit the blocked signals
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
