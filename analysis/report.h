// stats.json: counters per pass and per frame, named as in the contract.
#pragma once
#include <nlohmann/json.hpp>
#include <vector>

#include "sim/device.h"
#include "sim/graph.h"

namespace tessera {

// Counters with their derived figures (overdraw, depth complexity, lights per pixel, ...).
nlohmann::json counters_json(const Counters& c, uint64_t covered_pixels);
nlohmann::json pass_json(const PassRecord& p);
// Sums over all passes; covered_pixels, overdraw and depth_complexity over the geometry passes only
// (covered_pixels is the union of their pixels).
nlohmann::json frame_json(const std::vector<PassRecord>& passes);
nlohmann::json culled_json(const std::vector<RenderGraph::Culled>& culled);

}  // namespace tessera
