// Writers of compare.csv and compare.md over one table (rows: passes and the frame; columns per arch).
#include "compare.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <vector>

#include "sim/common.h"

namespace tessera {

namespace {

const char* kColumns[] = {"cycles", "time_ms", "bottleneck", "dram_bytes", "dram_read_bytes", "dram_write_bytes", "energy_pj_dram"};

std::string cell(const nlohmann::json& row, const std::string& col) {
  if (row.is_null()) return "";
  auto num = [](const nlohmann::json& v) -> std::string {
    if (v.is_number_integer() || v.is_number_unsigned()) return std::to_string(v.get<int64_t>());
    if (v.is_number()) {
      char b[64];
      std::snprintf(b, sizeof b, "%.6g", v.get<double>());
      return b;
    }
    return v.is_string() ? v.get<std::string>() : "";
  };
  if (col == "dram_bytes") {
    if (!row.contains("dram_read_bytes")) return "";
    return std::to_string(row["dram_read_bytes"].get<uint64_t>() + row["dram_write_bytes"].get<uint64_t>());
  }
  if (col == "energy_pj_dram") return row.contains("energy_pj") ? num(row["energy_pj"]["dram"]) : "";
  return row.contains(col) ? num(row[col]) : "";
}

void write_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    if (!f) throw InputError("cannot write " + tmp);
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace

void write_arch_comparison(const std::map<std::string, nlohmann::json>& stats_by_arch, const std::string& out_dir) {
  std::vector<std::string> archs, rows;
  for (const auto& [name, stats] : stats_by_arch) {
    archs.push_back(name);
    if (stats.contains("passes"))
      for (const auto& p : stats["passes"]) {
        const std::string n = p.value("name", "");
        if (std::find(rows.begin(), rows.end(), n) == rows.end()) rows.push_back(n);
      }
  }
  rows.push_back("frame");
  auto row_of = [&](const nlohmann::json& stats, const std::string& row) -> nlohmann::json {
    if (row == "frame") return stats.value("frame", nlohmann::json());
    if (stats.contains("passes"))
      for (const auto& p : stats["passes"])
        if (p.value("name", "") == row) return p;
    return nlohmann::json();
  };
  std::string csv = "pass", md = "| pass |", rule = "|---|";
  for (const std::string& a : archs)
    for (const char* c : kColumns) {
      // Appends one piece at a time (GCC 12 warns falsely, -Wrestrict, on chained operator+ here).
      csv.append(",").append(a).append(":").append(c);
      md.append(" ").append(a).append(" ").append(c).append(" |");
      rule += "---:|";
    }
  csv += "\n";
  md += "\n" + rule + "\n";
  for (const std::string& r : rows) {
    csv += r;
    md += "| " + r + " |";
    for (const std::string& a : archs) {
      const nlohmann::json row = row_of(stats_by_arch.at(a), r);
      for (const char* c : kColumns) {
        const std::string v = cell(row, c);
        csv.append(",").append(v);
        md.append(" ").append(v).append(" |");
      }
    }
    csv += "\n";
    md += "\n";
  }
  std::filesystem::create_directories(out_dir);
  write_atomically(out_dir + "/compare.csv", csv);
  write_atomically(out_dir + "/compare.md", "# Architecture comparison\n\n" + md);
}

}  // namespace tessera
