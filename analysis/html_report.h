// `tessera report`: one self-contained HTML file (inline SVG charts, images as base64 PNG, no external
// URL) over run folders (single- or multi-architecture) and sweep folders. docs/report.md lists what it shows.
#pragma once
#include <string>
#include <vector>

namespace tessera {

// Throws InputError (one line naming the folder) when a folder is missing or is neither a run folder
// (stats.json, or <arch>/stats.json beside frame.png) nor a sweep folder (sweep.csv and sweep.json).
// Writes `out_html` through a temporary name.
void write_html_report(const std::vector<std::string>& dirs, const std::string& out_html);

// Small CSV reader for sweep.csv (RFC 4180 quoting): rows of fields, the header first.
std::vector<std::vector<std::string>> read_csv(const std::string& path);

}  // namespace tessera
