// `tessera recost FILE.tsev`: the architecture models fed again with a run's recorded model events
// (traces/events.h), no rendering; and the --fidelity override shared by run, replay and recost.
#pragma once
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "arch/config.h"
#include "run_report.h"

namespace tessera {

// --fidelity fast|detailed|sampled: sets model.fidelity of every architecture after --arch-set
// (config.json says set_by "--fidelity"). Empty: the presets' own. Anything else is bad input.
// "sampled": on run and replay, tile sampling inside every pass (model.fidelity = sampled); on recost
// (`recost` true), frame sampling with the detailed model on the sampled frames.
void apply_fidelity(std::vector<ArchConfig>& archs, const std::string& fidelity, bool recost = false);
void check_fidelity(const std::string& fidelity);

// What a .tsev file says about its run (meta section), and back.
nlohmann::json events_meta(const RunInfo& info, const std::vector<std::string>& arch_set, const std::string& fidelity);

void add_recost_command(CLI::App& app);
std::optional<int> run_recost_command();

}  // namespace tessera
