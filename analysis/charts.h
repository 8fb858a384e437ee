// Pictures for reports: DRAM bytes per pass as a stacked bar chart (SVG, with a legend).
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace tessera {

// `passes`: stats.json "passes" (each with "name" and "dram_bytes": {category: bytes}). One horizontal bar
// per pass, stacked by category, scaled to the largest pass, labelled with the pass's total in MB.
std::string dram_bar_chart_svg(const nlohmann::json& passes, const std::string& title);

}  // namespace tessera
