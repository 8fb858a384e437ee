#include "cmd_recost.h"

#include <tbb/global_control.h>

#include <chrono>
#include <cstdio>

#include "sim/common.h"
#include "traces/events.h"

namespace tessera {

void check_fidelity(const std::string& f) {
  if (f == "sampled")
    throw InputError("--fidelity: 'sampled' (tile, draw and frame sampling) is not built yet; use fast or detailed "
                     "(docs/fidelity.md)");
  if (f.empty() || f == "fast" || f == "detailed") return;
  throw InputError("--fidelity: expected fast, detailed or sampled, got '" + f + "'");
}

void apply_fidelity(std::vector<ArchConfig>& archs, const std::string& f) {
  check_fidelity(f);
  if (f.empty()) return;
  const std::vector<ArchSet> sets = parse_arch_sets({"model.fidelity=" + f});
  for (ArchConfig& a : archs) {
    apply_arch_sets(a, sets);
    a.set_by["model.fidelity"] = "--fidelity";
    a.set_at["model.fidelity"] = "--fidelity " + f;
  }
}

nlohmann::json events_meta(const RunInfo& i, const std::vector<std::string>& arch_set, const std::string& fidelity) {
  return {{"tool", std::string("tessera ") + kVersion},
          {"scene", {{"name", i.scene_name}, {"source", i.scene_source}, {"triangles", i.scene_triangles}}},
          {"workload", {{"name", i.workload}, {"options", i.options}}},
          {"effects", effects_json(i.effects)},
          {"reference_spp", i.reference_spp},
          {"arch", i.arch},
          {"arch_set", arch_set},
          {"fidelity", fidelity},
          {"run", {{"width", i.width}, {"height", i.height}, {"frames", i.frames}, {"fps", i.fps}, {"lights", i.lights},
                   {"threads", i.threads}}}};
}

namespace {

struct RecostArgs {
  std::string file, arch, fidelity, out;
  std::vector<std::string> arch_set;
  int threads = 0;
};
RecostArgs recost_args;
CLI::App* recost_cmd = nullptr;

int cmd_recost(const RecostArgs& a) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  check_fidelity(a.fidelity);
  std::unique_ptr<tbb::global_control> threads;
  if (a.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, a.threads);
  trace::EventReader reader(a.file);
  const nlohmann::json& m = reader.meta();
  RunInfo info;
  std::vector<std::string> rec_sets;
  std::string rec_fidelity;
  try {
    info.scene_name = m.at("scene").at("name").get<std::string>();
    info.scene_source = m.at("scene").at("source").get<std::string>();
    info.scene_triangles = m.at("scene").at("triangles").get<size_t>();
    info.workload = m.at("workload").at("name").get<std::string>();
    info.options = m.at("workload").at("options").get<std::map<std::string, std::string>>();
    for (const auto& e : m.at("effects"))
      info.effects.push_back({e.at("name").get<std::string>(), e.at("options").get<std::map<std::string, std::string>>()});
    info.reference_spp = m.at("reference_spp").get<uint32_t>();
    info.arch = m.at("arch").get<std::string>();
    rec_sets = m.at("arch_set").get<std::vector<std::string>>();
    rec_fidelity = m.at("fidelity").get<std::string>();
    const nlohmann::json& run = m.at("run");
    info.width = run.at("width").get<uint32_t>();
    info.height = run.at("height").get<uint32_t>();
    info.frames = run.at("frames").get<int>();
    info.fps = run.at("fps").get<double>();
    info.lights = run.at("lights").get<int>();
    info.threads = run.at("threads").get<int>();
  } catch (const nlohmann::json::exception& e) {
    reader.fail(std::string("meta: missing or mistyped field (") + e.what() + ")");
  }
  if (info.frames < 1 || info.width < 1 || info.height < 1) reader.fail("meta: impossible run size");
  // Without --arch: the recorded architectures with the recorded --arch-set and --fidelity.
  std::vector<std::string> sets = a.arch_set;
  std::string fidelity = a.fidelity;
  if (a.arch.empty()) {
    sets.insert(sets.begin(), rec_sets.begin(), rec_sets.end());
    if (fidelity.empty()) fidelity = rec_fidelity;
  } else {
    info.arch = a.arch;
  }
  const std::vector<ArchSet> arch_sets = parse_arch_sets(sets);
  std::vector<ArchConfig> archs = load_arch_list(info.arch);
  for (ArchConfig& arch : archs) apply_arch_sets(arch, arch_sets);
  apply_fidelity(archs, fidelity);
  const double load_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  OutputDir out(a.out);
  Device dev;
  RunReport report(dev, out, info);
  report.set_images(false);
  for (const ArchConfig& arch : archs) report.add_architecture(arch);
  report.add_host_ms("load", load_ms);
  const auto t1 = Clock::now();
  trace::EventReader::Hooks hooks;
  hooks.begin_frame = [&](int f) {
    if (f < 0 || f >= info.frames) reader.fail("frame " + std::to_string(f) + " outside the recorded run");
    report.begin_frame(f);
  };
  hooks.end_frame = [&](int f, const nlohmann::json& j) { report.end_frame_recorded(f, j); };
  reader.replay(dev, *report.observer(), hooks);
  report.add_host_ms("recost", std::chrono::duration<double, std::milli>(Clock::now() - t1).count());
  report.write();
  std::printf("tessera: re-costed %s (%s on %s, %ux%u, %d frame(s)) on %s: stats in %s\n", a.file.c_str(),
              info.workload.c_str(), info.scene_name.c_str(), info.width, info.height, info.frames, info.arch.c_str(),
              a.out.c_str());
  return 0;
}

}  // namespace

void add_recost_command(CLI::App& app) {
  recost_cmd = app.add_subcommand("recost", "cost recorded model events (run --record-events) again, without rendering");
  recost_cmd->add_option("file", recost_args.file, "model event file (.tsev)")->required();
  recost_cmd->add_option("--arch", recost_args.arch,
                         "architecture preset or .toml file, or a comma-separated list (default: the recorded ones, with "
                         "their recorded --arch-set and --fidelity)");
  recost_cmd->add_option("--arch-set", recost_args.arch_set,
                         "architecture parameter KEY=VALUE (repeatable), applied to every --arch, as for `run`");
  recost_cmd->add_option("--fidelity", recost_args.fidelity, "model fidelity fast|detailed|sampled, overriding the preset");
  recost_cmd->add_option("--threads", recost_args.threads, "worker threads (0 = all cores); results do not depend on it");
  recost_cmd->add_option("--out", recost_args.out, "output directory")->required();
}

std::optional<int> run_recost_command() {
  if (recost_cmd && *recost_cmd) return cmd_recost(recost_args);
  return std::nullopt;
}

}  // namespace tessera
