#include "cmd_recost.h"

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>

#include "analysis/sampling.h"
#include "arch/fast_inputs_codec.h"
#include "sim/common.h"
#include "sim/texture_zeroing.h"
#include "traces/events.h"

namespace tessera {

void check_fidelity(const std::string& f) {
  if (f.empty() || f == "fast" || f == "detailed" || f == "sampled") return;
  throw InputError("--fidelity: expected fast, detailed or sampled, got '" + f + "'");
}

void apply_fidelity(std::vector<ArchConfig>& archs, const std::string& f, bool recost) {
  check_fidelity(f);
  if (f.empty()) return;
  // Sampled: on run and replay, tile sampling inside every pass (model.fidelity = sampled); on recost,
  // frame sampling with the detailed model on the sampled frames.
  const std::vector<ArchSet> sets = parse_arch_sets({"model.fidelity=" + std::string(f == "sampled" && recost ? "detailed" : f)});
  for (ArchConfig& a : archs) {
    apply_arch_sets(a, sets);
    a.set_by["model.fidelity"] = "--fidelity";
    a.set_at["model.fidelity"] = "--fidelity " + f;
    if (f == "sampled") a.set_by["model.fidelity"] = "--fidelity sampled";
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
  double sampling_threshold = 0.05;
  uint64_t sampling_seed = 1;
};

// A frame's functional signature: every numeric counter of every pass (host_* aside), in pass and key
// order; frames are only compared with frames that ran the same passes.
std::pair<std::string, std::vector<double>> frame_signature(const nlohmann::json& f) {
  std::pair<std::string, std::vector<double>> out;
  for (const auto& p : f.at("passes")) {
    out.first += p.at("name").get<std::string>() + "\n";
    for (auto it = p.begin(); it != p.end(); ++it)
      if (it.value().is_number() && it.key().rfind("host_", 0) != 0) out.second.push_back(it.value().get<double>());
  }
  return out;
}

// --fidelity sampled: frames clustered by signature, two frames (SRS) of each cluster costed at the
// detailed fidelity in frame order, every other frame given the costs of the costed frame of its cluster
// nearest in signature; the totals over frames estimated with their 95% intervals.
void recost_sampled(const trace::EventReader& reader, Device& dev, RunReport& report, const RunInfo& info,
                    const RecostArgs& a) {
  const auto spans = reader.frame_spans();
  const size_t n = spans.size();
  if (n != size_t(info.frames)) reader.fail("meta: " + std::to_string(n) + " frame spans for " + std::to_string(info.frames) + " frames");
  std::vector<nlohmann::json> fstats(n);
  std::vector<std::string> group(n);
  std::vector<std::vector<double>> sig(n);
  try {
    for (size_t f = 0; f < n; ++f) {
      fstats[f] = reader.frame_stats(spans[f]);
      std::tie(group[f], sig[f]) = frame_signature(fstats[f]);
    }
  } catch (const nlohmann::json::exception& e) {
    reader.fail(std::string("recorded frame stats: ") + e.what());
  }
  // Clusters within each group of frames with the same passes. The first frame is a group of its own:
  // it starts from cold model state (empty caches, no transaction-elimination signatures), so its costs
  // differ from later frames with the same signature.
  std::vector<uint32_t> cluster_of(n, 0);
  std::map<std::string, std::vector<uint32_t>> groups;
  for (uint32_t f = 0; f < n; ++f) groups[(f == 0 ? "first frame\n" : "") + group[f]].push_back(f);
  uint32_t clusters = 0;
  for (const auto& [key, frames] : groups) {
    std::vector<std::vector<double>> s;
    for (uint32_t f : frames) s.push_back(sig[f]);
    const sampling::Clusters c = sampling::cluster_frames(s, a.sampling_threshold);
    for (size_t k = 0; k < frames.size(); ++k) cluster_of[frames[k]] = clusters + c.cluster_of[k];
    clusters += uint32_t(c.representative.size());
  }
  const sampling::Plan plan = sampling::plan_stratified(cluster_of, 1e-9, a.sampling_seed);  // min(N_h, 2) each
  std::vector<uint32_t> costed;
  for (uint32_t f = 0; f < n; ++f)
    if (plan.sampled[f]) costed.push_back(f);
  // Nearest costed frame of the same cluster (normalised signature distance; lowest index on ties).
  std::vector<uint32_t> source(n);
  for (uint32_t f = 0; f < n; ++f) {
    double best = INFINITY;
    for (uint32_t g : plan.picked[cluster_of[f]]) {
      double d = 0.0;
      for (size_t k = 0; k < sig[f].size(); ++k) {
        const double m = std::max(std::abs(sig[f][k]), std::abs(sig[g][k]));
        if (m > 0) d += (sig[f][k] - sig[g][k]) * (sig[f][k] - sig[g][k]) / (m * m);
      }
      if (d < best) best = d, source[f] = g;
    }
  }
  reader.create_resources(dev);
  std::map<uint32_t, RunReport::CostSnapshot> snaps;
  trace::EventReader::Hooks hooks;
  hooks.begin_frame = [&](int f) { report.begin_frame(f); };
  hooks.end_frame = [&](int f, const nlohmann::json&) { snaps[uint32_t(f)] = report.snapshot_costs(); };
  for (uint32_t f : costed) reader.replay_span(dev, *report.observer(), hooks, spans[f][0], spans[f][2]);
  for (uint32_t f = 0; f < n; ++f) {
    if (!snaps.count(source[f])) reader.fail("frame " + std::to_string(source[f]) + " has no frame records");
    report.end_frame_recorded(int(f), fstats[f], &snaps.at(source[f]));
  }
  for (size_t ai = 0; ai < report.architectures(); ++ai) {
    std::vector<double> cycles(n, 0.0), dram(n, 0.0);
    for (uint32_t f : costed) {
      cycles[f] = snaps.at(f).frame[ai].cycles;
      dram[f] = double(snaps.at(f).frame[ai].dram_total_bytes());
    }
    const sampling::Estimate ec = sampling::estimate_total(plan, cycles), ed = sampling::estimate_total(plan, dram);
    report.set_sampling_stats(ai, {{"method", "frames"},
                                   {"threshold", a.sampling_threshold},
                                   {"seed", a.sampling_seed},
                                   {"frames", n},
                                   {"clusters", clusters},
                                   {"frames_costed", costed.size()},
                                   {"costed_frames", costed},
                                   {"cluster_of_frame", cluster_of},
                                   {"cost_source_of_frame", source},
                                   {"frames_cycles", ec.total},
                                   {"frames_cycles_ci95", ec.ci95},
                                   {"frames_dram_bytes", ed.total},
                                   {"frames_dram_bytes_ci95", ed.ci95}});
  }
}
// A re-cost is a short process that allocates and frees the same per-draw and per-pass arrays many
// times, and on this VM a page fault costs about 10 us: a third of a fast re-cost was faults. So the
// heap is grown once by 256 MiB (address space; a page costs only when touched), advised as
// transparent huge pages (one fault per 2 MiB touched, as glibc's glibc.malloc.hugetlb=1 tunable does,
// which cannot be set from inside the process), and neither trimmed nor bypassed by mmap for blocks up
// to 32 MiB (glibc's limit; the mmap threshold is set for the whole executable in big_pages.cpp), so freed
// memory is reused rather than faulted in again.
void heap_on_huge_pages() {
  constexpr size_t kPad = size_t(256) << 20, kHuge = size_t(2) << 20;
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, int(kPad));
  void* p = std::malloc(kHuge);  // more than the heap's top holds: sbrk grows it by this plus the pad
  if (!p) return;
  const uintptr_t begin = (uintptr_t(p) + kHuge - 1) & ~uintptr_t(kHuge - 1);
  const uintptr_t end = uintptr_t(sbrk(0)) & ~uintptr_t(kHuge - 1);
  std::free(p);
#ifdef MADV_HUGEPAGE
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // advice: may be ignored
#endif
  mallopt(M_TOP_PAD, 0);
}

RecostArgs recost_args;
CLI::App* recost_cmd = nullptr;

int cmd_recost(const RecostArgs& a) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  heap_on_huge_pages();
  // The recorded textures are made at their sizes, but a pass costed from fast inputs reads no texel.
  set_texture_zero_on_first_touch(true);
  check_fidelity(a.fidelity);
  if (!(a.sampling_threshold >= 0.0) || !std::isfinite(a.sampling_threshold))
    throw InputError("--sampling-threshold: must be a finite number >= 0, got " + std::to_string(a.sampling_threshold));
  std::unique_ptr<tbb::global_control> threads;
  if (a.threads > 0) threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, a.threads);
  trace::EventReader reader(a.file);  // non-const: the models ask it for tile ops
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
  apply_fidelity(archs, fidelity, true);
  if (!reader.buffer_reads_recorded())
    for (const ArchConfig& arch : archs)
      if (arch.s("model.fidelity") != "fast")
        reader.fail("recorded without shader buffer reads (meta buffer_reads false), which --fidelity " +
                    (fidelity.empty() ? arch.s("model.fidelity") : fidelity) + " on " + arch.name + " needs");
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
  if (fidelity == "sampled") recost_sampled(reader, dev, report, info, a);
  else {
    // Fast models cost a pass from its recorded fast inputs when the file has them for their key;
    // the tile ops are inflated and replayed only for passes some model still needs them for.
    report.set_fast_inputs(reader.fast_inputs());
    reader.replay(dev, *report.observer(), hooks, reader.fast_inputs());
  }
  report.add_host_ms("recost", std::chrono::duration<double, std::milli>(Clock::now() - t1).count());
  // Fast inputs exist only for the recording run's own configurations at the fast fidelity: say so for a
  // fast architecture without any (its passes replayed the streams; exact, but no faster than detailed).
  std::vector<std::string> without;
  if (fidelity != "sampled" && reader.version() >= 3)
    for (size_t i = 0; i < archs.size(); ++i) {
      if (archs[i].s("model.fidelity") != "fast") continue;
      const std::string key = arch::fast_surface_key(archs[i]);
      if (reader.fast_inputs()->has_key(key)) continue;
      without.push_back(archs[i].name);
      report.set_recost_stats(i, {{"fast_inputs_recorded", false},
                                  {"passes_from_fast_inputs", reader.passes_from_fast_inputs()},
                                  {"passes", reader.passes_replayed()},
                                  {"note", "the recording has no fast inputs for this configuration (they are recorded for the "
                                           "recording run's own architectures at the fast fidelity): its passes replayed the "
                                           "recorded streams"}});
    }
  report.write();
  if (!without.empty()) {
    std::string names;
    for (const std::string& n : without) names += (names.empty() ? "" : ", ") + n;
    std::fprintf(stderr, "tessera: %s has no fast inputs for %s (recorded for %s): replayed the recorded streams instead (exact, as slow as a detailed recost)\n",
                 a.file.c_str(), names.c_str(),
                 (m.at("arch").get<std::string>() + (rec_fidelity.empty() ? "" : " at --fidelity " + rec_fidelity)).c_str());
  }
  std::printf("tessera: re-costed %s (%s on %s, %ux%u, %d frame(s)) on %s: stats in %s\n", a.file.c_str(),
              info.workload.c_str(), info.scene_name.c_str(), info.width, info.height, info.frames, info.arch.c_str(),
              a.out.c_str());
  std::printf("%s\n", report.skipped_line().c_str());
  if (fidelity != "sampled")
    std::printf("tessera: costed from recorded fast inputs: %llu of %llu passes (their tile ops, pixel planes and texels not read)\n",
                static_cast<unsigned long long>(reader.passes_from_fast_inputs()),
                static_cast<unsigned long long>(reader.passes_replayed()));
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
  recost_cmd->add_option("--sampling-threshold", recost_args.sampling_threshold,
                         "--fidelity sampled: frames whose normalised signatures are closer than this share a cluster")
      ->capture_default_str();
  recost_cmd->add_option("--sampling-seed", recost_args.sampling_seed, "--fidelity sampled: seed of the frames sampled")
      ->capture_default_str();
  recost_cmd->add_option("--threads", recost_args.threads, "worker threads (0 = all cores); results do not depend on it");
  recost_cmd->add_option("--out", recost_args.out, "output directory")->required();
}

std::optional<int> run_recost_command() {
  if (recost_cmd && *recost_cmd) return cmd_recost(recost_args);
  return std::nullopt;
}

}  // namespace tessera
