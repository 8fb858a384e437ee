#include "cmd_trace.h"

#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "analysis/image_io.h"
#include "arch/config.h"
#include "cmd_recost.h"
#include "sim/common.h"
#ifdef TESSERA_HAVE_SPIRV
#include "spirv/module.h"
#endif

namespace tessera {

namespace {

trace::CameraFields to_fields(const CameraParams& c) {
  trace::CameraFields f;
  for (int k = 0; k < 3; ++k) {
    f.eye[k] = c.eye[k];
    f.target[k] = c.target[k];
    f.up[k] = c.up[k];
  }
  f.fovy_deg = c.fovy_deg;
  f.znear = c.znear;
  f.zfar = c.zfar;
  return f;
}
CameraParams from_fields(const trace::CameraFields& f) {
  CameraParams c;
  c.eye = {f.eye[0], f.eye[1], f.eye[2]};
  c.target = {f.target[0], f.target[1], f.target[2]};
  c.up = {f.up[0], f.up[1], f.up[2]};
  c.fovy_deg = f.fovy_deg;
  c.znear = f.znear;
  c.zfar = f.zfar;
  return c;
}

nlohmann::json meta_of(const RunInfo& i) {
  return {{"tool", std::string("tessera ") + kVersion},
          {"scene", {{"name", i.scene_name}, {"source", i.scene_source}, {"triangles", i.scene_triangles}}},
          {"workload", {{"name", i.workload}, {"options", i.options}}},
          {"effects", effects_json(i.effects)},
          {"arch", i.arch},
          {"run", {{"width", i.width}, {"height", i.height}, {"frames", i.frames}, {"fps", i.fps}, {"lights", i.lights}}}};
}

RunInfo info_of(const trace::TraceReader& r) {
  const nlohmann::json& m = r.meta();
  RunInfo i;
  try {
    i.scene_name = m.at("scene").at("name").get<std::string>();
    i.scene_source = m.at("scene").at("source").get<std::string>();
    i.scene_triangles = m.at("scene").at("triangles").get<size_t>();
    i.workload = m.at("workload").at("name").get<std::string>();
    i.options = m.at("workload").at("options").get<std::map<std::string, std::string>>();
    i.arch = m.at("arch").get<std::string>();
    const nlohmann::json& run = m.at("run");
    i.width = run.at("width").get<uint32_t>();
    i.height = run.at("height").get<uint32_t>();
    i.frames = run.at("frames").get<int>();
    i.fps = run.at("fps").get<double>();
    i.lights = run.at("lights").get<int>();
    if (m.contains("effects"))
      for (const auto& e : m.at("effects"))
        i.effects.push_back({e.at("name").get<std::string>(), e.at("options").get<std::map<std::string, std::string>>()});
  } catch (const nlohmann::json::exception& e) {
    r.fail("meta", 0, std::string("missing or mistyped field (") + e.what() + ")");
  }
  if (i.frames < 1 || uint32_t(i.frames) != r.frame_count())
    r.fail("meta", 0, "run.frames " + std::to_string(i.frames) + " disagrees with the header's frame count " +
                          std::to_string(r.frame_count()));
  return i;
}

std::string mib(uint64_t bytes) {
  char s[32];
  std::snprintf(s, sizeof s, "%.2f MiB", double(bytes) / (1024.0 * 1024.0));
  return s;
}

struct TraceArgs {
  std::string file, arch, out, fidelity;
  std::string outputs = "default";  // replay --outputs minimal|default, as run
  std::vector<std::string> arch_set;
  int threads = 0;
};
TraceArgs replay_args, info_args, validate_args;
CLI::App *replay_cmd = nullptr, *info_cmd = nullptr, *validate_cmd = nullptr;

int cmd_replay(const TraceArgs& a) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  if (a.outputs != "minimal" && a.outputs != "default")
    throw InputError("--outputs: expected minimal or default, got '" + a.outputs + "'");
  trace::TraceReader reader(a.file);
  RunInfo info = info_of(reader);
  info.minimal_outputs = a.outputs == "minimal";
  if (!a.arch.empty()) info.arch = a.arch;
  // As `run`: a comma-separated list, each architecture costing the same functional replay.
  const std::vector<ArchSet> arch_sets = parse_arch_sets(a.arch_set);
  std::vector<ArchConfig> archs = load_arch_list(info.arch);
  for (ArchConfig& arch : archs) apply_arch_sets(arch, arch_sets);
  apply_fidelity(archs, a.fidelity);
  info.threads = a.threads;
  std::unique_ptr<tbb::global_control> threads;
  if (a.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, a.threads);
  OutputDir out(a.out);
  Device dev;
  RunReport report(dev, out, info);
  for (const ArchConfig& arch : archs) report.add_architecture(arch);
  Progress progress;
  progress.frames = info.frames;
  dev.set_progress([&](const std::string& p, const char* unit, size_t d, size_t t) { progress(p, unit, d, t); });
  float time_s = 0.0f;
  CameraParams camera;
  trace::ReplayHooks hooks;
  hooks.frame_begin = [&](const trace::FrameBeginCmd& c) {
    progress.frame = int(c.frame);
    time_s = c.time_s;
    camera = from_fields(c.camera);
    report.begin_frame(int(c.frame));
  };
  hooks.frame_end = [&](const trace::FrameEndCmd& c) {
    FrameOutput fo;
    fo.hdr = c.hdr.id;
    fo.display = c.display.id;
    fo.culled = c.culled;
    fo.uses = c.uses;
    if (dev.texture(fo.display).format() != Format::RGBA8_SRGB)
      reader.fail("commands", 0, "frame " + std::to_string(c.frame) + ": display image is not RGBA8_SRGB");
    report.end_frame(int(c.frame), time_s, fo, camera);
  };
  // Captured Vulkan frames: the image the driver presented, and how Tessera's display image differs.
  hooks.present = [&](const trace::PresentCmd& c, const std::vector<uint8_t>& presented) {
    const Texture& disp = dev.texture(c.display.id);
    const uint8_t* ours = disp.data(0);
    uint64_t differing = 0;
    int max_diff = 0;
    double sq = 0;
    for (size_t p = 0; p < size_t(c.width) * c.height; ++p) {
      bool differs = false;
      for (int k = 0; k < 3; ++k) {  // RGB; alpha is not displayed
        const int d = std::abs(int(ours[4 * p + k]) - int(presented[4 * p + k]));
        sq += double(d) * d;
        max_diff = std::max(max_diff, d);
        differs |= d != 0;
      }
      differing += differs;
    }
    const double mse = sq / (3.0 * double(c.width) * c.height);
    const std::string dir = "reference/";
    const std::string tag = info.frames > 1 ? "presented." + std::to_string(c.frame) : std::string("presented");
    write_png(out.file(dir + tag + ".png"), c.width, c.height, presented.data());
    nlohmann::json j = {{"frame", c.frame},
                        {"width_px", c.width},
                        {"height_px", c.height},
                        {"psnr_db", mse > 0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : -1.0},
                        {"psnr_infinite", mse == 0},
                        {"pixels_differing", differing},
                        {"max_abs_difference", max_diff},
                        {"note", "frame.png (Tessera) against the image the driver presented (8-bit RGB, peak 255)"}};
    out.write_text(dir + tag + ".json", j.dump(2) + "\n");
    std::printf("tessera: frame %u against the presented image: %llu of %llu pixels differ (max %d/255), PSNR %s dB\n", c.frame,
                (unsigned long long)differing, (unsigned long long)c.width * c.height, max_diff,
                mse > 0 ? std::to_string(10.0 * std::log10(255.0 * 255.0 / mse)).c_str() : "inf");
  };
  trace::replay(reader, dev, hooks);
  report.add_host_ms("replay", std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  progress.note("writing images and stats");
  report.write();
  progress.finish();
  std::printf("tessera: replayed %s (%s on %s, %ux%u, %d frame(s)): images and stats in %s\n", a.file.c_str(),
              info.workload.c_str(), info.scene_name.c_str(), info.width, info.height, info.frames, a.out.c_str());
  std::printf("%s\n", report.skipped_line().c_str());
  return 0;
}

int cmd_info(const TraceArgs& a, bool full) {
  trace::TraceReader reader(a.file);
  const RunInfo info = info_of(reader);
  const trace::TraceSummary s = trace::validate(reader, full);
  if (full) {
    std::printf("%s: valid (format version %u, %llu commands, %llu frames, every reference and checksum checked)\n",
                a.file.c_str(), reader.format_version(), (unsigned long long)s.commands, (unsigned long long)s.frames);
    return 0;
  }
  std::printf("file:       %s (%s, %llu bytes), format version %u, written by tessera %s\n", a.file.c_str(),
              mib(reader.file_bytes()).c_str(), (unsigned long long)reader.file_bytes(), reader.format_version(),
              reader.tool_version().c_str());
  std::printf("run:        %s on %s (%s, %zu triangles), arch %s, %ux%u, %d frame(s) at %g fps, %d generated lights\n",
              info.workload.c_str(), info.scene_name.c_str(), info.scene_source.empty() ? "embedded" : info.scene_source.c_str(),
              info.scene_triangles, info.arch.c_str(), info.width, info.height, info.frames, info.fps, info.lights);
  std::printf("frames:     %llu\n", (unsigned long long)s.frames);
  std::printf("passes:     %llu\n", (unsigned long long)s.passes);
  std::printf("draws:      %llu\n", (unsigned long long)s.draws);
  std::printf("dispatches: %llu\n", (unsigned long long)s.dispatches);
  for (const std::string& sh : s.shader_names) std::printf("shader:     %s\n", sh.c_str());
  for (const std::string& p : s.pass_lines) std::printf("pass:       %s\n", p.c_str());
  std::printf("resources:  %llu textures, %llu buffers\n", (unsigned long long)s.textures, (unsigned long long)s.buffers);
  std::printf("commands:   %llu (uniform data %llu bytes)\n", (unsigned long long)s.commands, (unsigned long long)s.uniform_bytes);
  std::printf("uploads:    %s in total; %llu distinct blobs, %s raw, %s stored\n", mib(s.upload_bytes).c_str(),
              (unsigned long long)s.blob_count, mib(s.blob_raw_bytes).c_str(), mib(s.blob_stored_bytes).c_str());
  for (const trace::SectionInfo& sec : reader.sections())
    std::printf("section:    %-8s offset %10llu  size %10llu bytes  crc32 %08x\n", sec.name.c_str(),
                (unsigned long long)sec.offset, (unsigned long long)sec.size_bytes, sec.crc);
  return 0;
}

}  // namespace

RunRecording::RunRecording(const std::string& path, Device& dev) : path_(path), dev_(dev) {
  tmp_ = path + ".tmp-" + std::to_string(::getpid());
  recorder_ = std::make_unique<trace::TraceRecorder>(tmp_);
  dev_.set_recorder(recorder_.get());
}

RunRecording::~RunRecording() {
  if (dev_.recorder() == recorder_.get()) dev_.set_recorder(nullptr);
  recorder_.reset();  // removes an unfinished file
  if (!committed_) {
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
  }
}

void RunRecording::frame_begin(int frame, float time_s, const CameraParams& camera) {
  recorder_->record(trace::FrameBeginCmd{uint32_t(frame), time_s, to_fields(camera)});
}

void RunRecording::frame_end(int frame, const FrameOutput& out) {
  recorder_->record(trace::FrameEndCmd{uint32_t(frame), {out.hdr}, {out.display}, out.culled, out.uses});
  frames_ = frame + 1;
}

void RunRecording::finish(const RunInfo& info) {
  dev_.set_recorder(nullptr);
  recorder_->finish(meta_of(info), uint32_t(frames_));
}

void RunRecording::commit() {
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) throw InputError("--record: cannot rename '" + tmp_ + "' to '" + path_ + "': " + ec.message());
  committed_ = true;
}

#ifdef TESSERA_HAVE_SPIRV
void load_spirv_module(const trace::ShaderModuleCmd& c, const std::vector<uint8_t>& spirv) {
  spirv::register_module(c.name, spirv::Stage(c.stage), c.entry, c.interface, spirv);
}
#endif

void add_trace_commands(CLI::App& app) {
#ifdef TESSERA_HAVE_SPIRV
  trace::set_shader_module_loader(&load_spirv_module);
#endif
  replay_cmd = app.add_subcommand("replay", "replay a recorded trace and write the same outputs as `run`");
  replay_cmd->add_option("file", replay_args.file, "trace file (.tstrace)")->required();
  replay_cmd->add_option("--arch", replay_args.arch, "architecture preset (default: the recorded one)");
  replay_cmd->add_option("--arch-set", replay_args.arch_set,
                         "architecture parameter KEY=VALUE (repeatable), applied to every --arch, as for `run`");
  replay_cmd->add_option("--fidelity", replay_args.fidelity, "model fidelity fast|detailed|sampled, overriding the preset");
  replay_cmd->add_option("--threads", replay_args.threads, "worker threads (0 = all cores); results do not depend on it");
  replay_cmd->add_option("--outputs", replay_args.outputs,
                         "minimal: stats.json, config.json and the frame images; default: also targets/, counters/, "
                         "overdraw.png and the per-architecture pictures");
  replay_cmd->add_option("--out", replay_args.out, "output directory")->required();
  CLI::App* tr = app.add_subcommand("trace", "trace file tools");
  tr->require_subcommand(1);
  info_cmd = tr->add_subcommand("info", "summary: frames, passes, draws, dispatches, resources and bytes");
  info_cmd->add_option("file", info_args.file, "trace file (.tstrace)")->required();
  validate_cmd = tr->add_subcommand("validate", "check every reference and checksum of a trace");
  validate_cmd->add_option("file", validate_args.file, "trace file (.tstrace)")->required();
}

std::optional<int> run_trace_commands() {
  if (replay_cmd && *replay_cmd) return cmd_replay(replay_args);
  if (info_cmd && *info_cmd) return cmd_info(info_args, false);
  if (validate_cmd && *validate_cmd) return cmd_info(validate_args, true);
  return std::nullopt;
}

}  // namespace tessera
