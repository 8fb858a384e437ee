#include "charts.h"

#include <algorithm>
#include <cstdio>
#include <sstream>
#include <vector>

namespace tessera {

namespace {

std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

}  // namespace

std::string dram_bar_chart_svg(const nlohmann::json& passes, const std::string& title) {
  // Categories in the contract's order, each with a fixed, distinguishable colour.
  static const std::pair<const char*, const char*> kCategories[] = {
      {"vertex", "#4e79a7"},          {"index", "#a0cbe8"},           {"varyings", "#f28e2b"},
      {"parameter_buffer", "#ffbe7d"}, {"texture", "#59a14f"},         {"attachment_load", "#8cd17d"},
      {"attachment_store", "#e15759"}, {"resolve", "#ff9d9a"},         {"buffer", "#79706e"},
      {"depth_metadata", "#bab0ac"},   {"compression_metadata", "#b07aa1"}};
  const int label_w = 150, bar_w = 520, row_h = 26, top = 40, legend_h = 20 * 6;
  double max_total = 1.0;
  for (const auto& p : passes) {
    double t = 0;
    if (p.contains("dram_bytes"))
      for (const auto& [k, v] : p["dram_bytes"].items()) t += v.get<double>();
    max_total = std::max(max_total, t);
  }
  const int rows = int(passes.size());
  const int height = top + rows * row_h + 30 + legend_h;
  const int width = label_w + bar_w + 110;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"10\" y=\"22\" font-size=\"15\" font-weight=\"bold\">" << escape(title) << "</text>\n";
  int y = top;
  for (const auto& p : passes) {
    o << "<text x=\"10\" y=\"" << y + 16 << "\">" << escape(p.value("name", std::string("?"))) << "</text>\n";
    double x = label_w, total = 0;
    for (const auto& [cat, colour] : kCategories) {
      const double v = p.contains("dram_bytes") ? p["dram_bytes"].value(cat, 0.0) : 0.0;
      total += v;
      const double w = v / max_total * bar_w;
      if (w <= 0) continue;
      o << "<rect x=\"" << x << "\" y=\"" << y + 4 << "\" width=\"" << w << "\" height=\"" << row_h - 8 << "\" fill=\"" << colour
        << "\"><title>" << cat << ": " << v << " bytes</title></rect>\n";
      x += w;
    }
    char mb[64];
    std::snprintf(mb, sizeof mb, "%.2f MB", total / 1e6);
    o << "<text x=\"" << x + 6 << "\" y=\"" << y + 16 << "\">" << mb << "</text>\n";
    y += row_h;
  }
  // Legend, three columns.
  y += 20;
  for (size_t i = 0; i < std::size(kCategories); ++i) {
    const int cx = 10 + int(i % 3) * 230, cy = y + int(i / 3) * 20;
    o << "<rect x=\"" << cx << "\" y=\"" << cy << "\" width=\"12\" height=\"12\" fill=\"" << kCategories[i].second << "\"/>";
    o << "<text x=\"" << cx + 18 << "\" y=\"" << cy + 11 << "\">" << kCategories[i].first << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace tessera
