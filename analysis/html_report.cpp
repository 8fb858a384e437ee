#include "html_report.h"

#include <stb_image_write.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "analysis/charts.h"
#include "analysis/image_io.h"
#include "sim/common.h"

namespace tessera {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

json load_json(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InputError(path + ": cannot be read");
  try {
    return json::parse(f);
  } catch (const json::exception& e) {
    throw InputError(path + ": malformed JSON (" + std::string(e.what()).substr(0, 120) + ")");
  }
}

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string o;
  o.reserve((in.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
    o += k[v >> 18], o += k[(v >> 12) & 63], o += k[(v >> 6) & 63], o += k[v & 63];
  }
  if (i + 1 == in.size()) {
    const uint32_t v = uint8_t(in[i]) << 16;
    o += k[v >> 18], o += k[(v >> 12) & 63], o += "==";
  } else if (i + 2 == in.size()) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8);
    o += k[v >> 18], o += k[(v >> 12) & 63], o += k[(v >> 6) & 63], o += '=';
  }
  return o;
}

void png_sink(void* ctx, void* data, int size) { static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size_t(size)); }

std::string encode_png(uint32_t w, uint32_t h, const std::vector<uint8_t>& rgba) {
  std::string png;
  if (!stbi_write_png_to_func(png_sink, &png, int(w), int(h), 4, rgba.data(), int(w * 4)))
    throw InternalError("PNG encoding of a report image failed");
  return png;
}

uint8_t srgb8(float v) {
  if (!(v > 0.0f)) return 0;
  if (v >= 1.0f) return 255;
  const float s = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
  return uint8_t(std::lround(s * 255.0f));
}

// An EXR target as a PNG: one channel as grey (linear, clamped), colour channels sRGB-encoded, clamped.
std::string exr_as_png(const std::string& path) {
  ExrImage img = read_exr(path);
  const size_t n = size_t(img.width) * img.height;
  std::vector<uint8_t> rgba(n * 4, 255);
  auto plane = [&](const char* name) -> const std::vector<float>* {
    for (size_t i = 0; i < img.names.size(); ++i)
      if (img.names[i] == name) return &img.planes[i];
    return nullptr;
  };
  const auto *r = plane("R"), *g = plane("G"), *b = plane("B");
  if (r && g && b) {
    for (size_t i = 0; i < n; ++i) rgba[4 * i] = srgb8((*r)[i]), rgba[4 * i + 1] = srgb8((*g)[i]), rgba[4 * i + 2] = srgb8((*b)[i]);
  } else {
    const std::vector<float>& p = img.planes.at(0);
    for (size_t i = 0; i < n; ++i) {
      const uint8_t v = uint8_t(std::lround(std::clamp(p[i], 0.0f, 1.0f) * 255.0f));
      rgba[4 * i] = rgba[4 * i + 1] = rgba[4 * i + 2] = v;
    }
  }
  return encode_png(img.width, img.height, rgba);
}

std::string img_tag(const std::string& png, const std::string& caption) {
  return "<figure><img alt=\"" + esc(caption) + "\" src=\"data:image/png;base64," + base64(png) + "\"><figcaption>" +
         esc(caption) + "</figcaption></figure>\n";
}

// Inline SVG in HTML needs no namespace declaration (and the report carries no URL at all).
std::string inline_svg(std::string svg) {
  const std::string ns = " xmlns=\"http://www.w3.org/2000/svg\"";
  for (size_t p; (p = svg.find(ns)) != std::string::npos;) svg.erase(p, ns.size());
  return svg;
}

std::string num(double v, int digits = 3) {
  char b[64];
  if (v != 0.0 && (std::fabs(v) >= 1e7 || std::fabs(v) < 1e-3)) std::snprintf(b, sizeof b, "%.*e", digits, v);
  else std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

std::string int_str(const json& v) {
  if (v.is_number_integer() || v.is_number_unsigned()) {
    std::string s = std::to_string(v.get<int64_t>()), o;
    for (size_t i = 0; i < s.size(); ++i) {
      if (i && (s.size() - i) % 3 == 0 && s[i - 1] != '-') o += ',';
      o += s[i];
    }
    return o;
  }
  if (v.is_number()) return num(v.get<double>());
  if (v.is_string()) return esc(v.get<std::string>());
  if (v.is_null()) return "-";
  return esc(v.dump());
}

double jnum(const json& j, const std::string& dotted) {
  const json* p = &j;
  size_t start = 0;
  while (true) {
    const size_t dot = dotted.find('.', start);
    const std::string key = dotted.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (!p->is_object() || !p->contains(key)) return 0.0;
    p = &(*p)[key];
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  return p->is_number() ? p->get<double>() : 0.0;
}

uint64_t kills(const json& p) {
  uint64_t k = 0;
  for (const char* n : {"early_z_killed", "hiz_killed", "hsr_killed", "fpk_killed", "lrz_killed"})
    if (p.contains(n) && p[n].is_number()) k += p[n].get<uint64_t>();
  return k;
}

// A perceptual-looking ramp (dark blue -> teal -> yellow) for heat maps.
std::string ramp(double t) {
  static const double stops[5][3] = {{48, 18, 59}, {40, 110, 190}, {30, 180, 150}, {170, 220, 60}, {250, 240, 40}};
  t = std::clamp(t, 0.0, 1.0) * 4.0;
  const int i = std::min(3, int(t));
  const double f = t - i;
  char b[16];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", int(stops[i][0] + f * (stops[i + 1][0] - stops[i][0])),
                int(stops[i][1] + f * (stops[i + 1][1] - stops[i][1])), int(stops[i][2] + f * (stops[i + 1][2] - stops[i][2])));
  return b;
}

// A tile map (tiles.json entry) as an SVG grid, scaled to about 420 px wide, with a legend.
std::string tile_map_svg(const json& m, uint32_t width_px, uint32_t height_px, const std::string& title, const std::string& unit) {
  const uint32_t tx = m.at("tiles_x"), ty = m.at("tiles_y"), tw = m.at("tile_width_px"), th = m.at("tile_height_px");
  const json& v = m.at("values");
  double max = 0;
  for (const json& x : v) max = std::max(max, x.get<double>());
  const double s = 420.0 / double(std::max(1u, width_px));
  const double W = width_px * s, H = height_px * s;
  std::ostringstream o;
  o << "<svg width=\"" << int(W) + 20 << "\" height=\"" << int(H) + 60 << "\" font-family=\"sans-serif\" font-size=\"12\">";
  o << "<text x=\"0\" y=\"14\">" << esc(title) << "</text><g transform=\"translate(0,22)\">";
  for (uint32_t y = 0; y < ty; ++y)
    for (uint32_t x = 0; x < tx; ++x) {
      const double val = v[size_t(y) * tx + x].get<double>();
      const double x0 = x * tw * s, y0 = y * th * s;
      const double w = std::min(double(tw), double(width_px) - x * tw) * s, h = std::min(double(th), double(height_px) - y * th) * s;
      o << "<rect x=\"" << num(x0, 1) << "\" y=\"" << num(y0, 1) << "\" width=\"" << num(w, 1) << "\" height=\"" << num(h, 1)
        << "\" fill=\"" << (val == 0 ? std::string("#000000") : ramp(max > 0 ? val / max : 0)) << "\"><title>tile " << x << "," << y
        << ": " << v[size_t(y) * tx + x].dump() << " " << esc(unit) << "</title></rect>";
    }
  o << "</g><g transform=\"translate(0," << int(H) + 30 << ")\">";
  for (int i = 0; i < 20; ++i) o << "<rect x=\"" << i * 10 << "\" y=\"0\" width=\"10\" height=\"10\" fill=\"" << ramp(i / 19.0) << "\"/>";
  o << "<text x=\"205\" y=\"10\">0 (black) .. " << int_str(json(uint64_t(max))) << " " << esc(unit) << "; " << tw << "x" << th
    << " px tiles</text></g></svg>\n";
  return o.str();
}

// Horizontal bars, one per (label, value), with the value printed.
std::string bars_svg(const std::string& title, const std::vector<std::pair<std::string, double>>& rows, const std::string& unit) {
  double max = 0;
  for (const auto& r : rows) max = std::max(max, r.second);
  const int label_w = 170, bar_w = 300, row_h = 22;
  std::ostringstream o;
  o << "<svg width=\"" << label_w + bar_w + 130 << "\" height=\"" << 30 + row_h * rows.size() + 6
    << "\" font-family=\"sans-serif\" font-size=\"12\"><text x=\"0\" y=\"16\" font-weight=\"bold\">" << esc(title) << "</text>";
  int y = 26;
  int i = 0;
  static const char* colours[] = {"#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#b07aa1", "#76b7b2"};
  for (const auto& [label, v] : rows) {
    const double w = max > 0 ? v / max * bar_w : 0;
    o << "<text x=\"0\" y=\"" << y + 15 << "\">" << esc(label) << "</text><rect x=\"" << label_w << "\" y=\"" << y + 3 << "\" width=\""
      << num(w, 1) << "\" height=\"" << row_h - 6 << "\" fill=\"" << colours[i++ % 6] << "\"/><text x=\"" << label_w + w + 5
      << "\" y=\"" << y + 15 << "\">" << num(v) << " " << esc(unit) << "</text>";
    y += row_h;
  }
  o << "</svg>\n";
  return o.str();
}

struct ArchRun {
  std::string arch, dir;  // dir holds stats.json, config.json, dram.svg, tiles.json of this architecture
  json stats, config, tiles;
};

struct RunFolder {
  std::string dir;
  std::vector<ArchRun> archs;
};

bool is_run_folder(const std::string& dir) {
  if (fs::exists(dir + "/stats.json")) return true;
  if (!fs::exists(dir + "/frame.png")) return false;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && fs::exists(e.path() / "stats.json")) return true;
  return false;
}

RunFolder load_run(const std::string& dir) {
  RunFolder r;
  r.dir = dir;
  auto add = [&](const std::string& d) {
    ArchRun a;
    a.dir = d;
    a.stats = load_json(d + "/stats.json");
    if (!a.stats.is_object() || !a.stats.contains("passes") || !a.stats.contains("frame"))
      throw InputError(d + "/stats.json: not a tessera stats file (no \"passes\" or \"frame\")");
    a.arch = a.stats.value("arch", std::string("?"));
    if (fs::exists(d + "/config.json")) a.config = load_json(d + "/config.json");
    if (fs::exists(d + "/tiles.json")) a.tiles = load_json(d + "/tiles.json");
    r.archs.push_back(std::move(a));
  };
  if (fs::exists(dir + "/stats.json")) {
    add(dir);
  } else {
    std::vector<std::string> subs;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory() && fs::exists(e.path() / "stats.json")) subs.push_back(e.path().string());
    std::sort(subs.begin(), subs.end());
    for (const std::string& s : subs) add(s);
    // Immediate-mode architectures first (the baseline), then the tilers, each by name.
    auto imr = [](const ArchRun& a) {
      for (const json& p : a.stats["passes"])
        if (p.value("render_mode", std::string()) == "imr") return true;
      return false;
    };
    std::stable_sort(r.archs.begin(), r.archs.end(), [&](const ArchRun& x, const ArchRun& y) { return imr(x) > imr(y); });
  }
  return r;
}

std::string kv_row(const std::string& k, const std::string& v) { return "<tr><th>" + esc(k) + "</th><td>" + v + "</td></tr>"; }

std::string run_summary(const RunFolder& r) {
  const json& st = r.archs[0].stats;
  std::string archs, effects;
  for (const ArchRun& a : r.archs) archs += (archs.empty() ? "" : ", ") + a.arch;
  if (st.contains("effects"))
    for (const json& e : st["effects"]) effects += (effects.empty() ? "" : ", ") + e.value("name", std::string());
  double host = 0;
  if (st.contains("host_ms"))
    for (const auto& [k, v] : st["host_ms"].items())
      if (v.is_number()) host += v.get<double>();
  std::string o = "<table class=\"kv\">";
  o += kv_row("folder", esc(r.dir));
  o += kv_row("scene", esc(st.value("scene", std::string())));
  if (r.archs[0].config.contains("scene")) o += kv_row("scene triangles", int_str(r.archs[0].config["scene"].value("triangles", json(0))));
  o += kv_row("workload", esc(st.value("workload", std::string())));
  o += kv_row("effects", esc(effects.empty() ? "-" : effects));
  o += kv_row("size", int_str(st.value("width", json(0))) + " x " + int_str(st.value("height", json(0))) + " px, " +
                          int_str(st.value("frames_rendered", json(1))) + " frame(s)");
  o += kv_row("architectures", esc(archs));
  o += kv_row("host time", num(host, 1) + " ms (load, prepare, render, write)");
  o += kv_row("tessera", esc(st.value("tessera_version", std::string())));
  return o + "</table>\n";
}

std::string frame_table(const RunFolder& r) {
  std::string o = "<table><tr><th>architecture</th><th>cycles</th><th>time ms</th><th>bottleneck</th><th>DRAM read bytes</th>"
                  "<th>DRAM write bytes</th><th>energy DRAM pJ</th><th>energy on-chip pJ</th><th>kills</th><th>fragments shaded</th>"
                  "<th>overdraw</th></tr>";
  for (const ArchRun& a : r.archs) {
    const json& f = a.stats["frame"];
    o += "<tr><td>" + esc(a.arch) + "</td><td>" + int_str(f.value("cycles", json(0))) + "</td><td>" + num(jnum(f, "time_ms")) +
         "</td><td>" + esc(f.value("bottleneck", std::string("-"))) + "</td><td>" + int_str(f.value("dram_read_bytes", json(0))) +
         "</td><td>" + int_str(f.value("dram_write_bytes", json(0))) + "</td><td>" + num(jnum(f, "energy_pj.dram")) + "</td><td>" +
         num(jnum(f, "energy_pj.onchip")) + "</td><td>" + int_str(json(kills(f))) + "</td><td>" +
         int_str(f.value("fragments_shaded", json(0))) + "</td><td>" + num(jnum(f, "overdraw")) + "</td></tr>";
  }
  return o + "</table>\n";
}

const char* kCategories[] = {"vertex", "index", "varyings", "parameter_buffer", "texture", "attachment_load",
                             "attachment_store", "resolve", "buffer", "depth_metadata", "compression_metadata"};

std::string pass_table(const ArchRun& a) {
  std::string o = "<table><tr><th>pass</th><th>kind</th><th>mode</th><th>cycles</th><th>time ms</th><th>bottleneck</th>";
  for (const char* c : kCategories) o += std::string("<th>DRAM ") + c + "</th>";
  o += "<th>tile px</th><th>tiles</th><th>peak tile bytes</th><th>early-Z</th><th>Hi-Z</th><th>HSR</th><th>FPK</th><th>LRZ</th></tr>";
  for (const json& p : a.stats["passes"]) {
    o += "<tr><td>" + esc(p.value("name", std::string())) + "</td><td>" + esc(p.value("kind", std::string())) + "</td><td>" +
         esc(p.value("render_mode", std::string("-"))) + "</td><td>" + int_str(p.value("cycles", json(0))) + "</td><td>" +
         num(jnum(p, "time_ms"), 4) + "</td><td>" + esc(p.value("bottleneck", std::string("-"))) + "</td>";
    for (const char* c : kCategories) o += "<td>" + int_str(json(uint64_t(jnum(p, std::string("dram_bytes.") + c)))) + "</td>";
    const uint64_t tw = uint64_t(jnum(p, "onchip.tile_width")), th = uint64_t(jnum(p, "onchip.tile_height"));
    o += "<td>" + (tw ? std::to_string(tw) + "x" + std::to_string(th) : std::string("-")) + "</td><td>" +
         int_str(json(uint64_t(jnum(p, "onchip.tiles")))) + "</td><td>" + int_str(json(uint64_t(jnum(p, "onchip.peak_occupancy_bytes")))) + "</td>";
    for (const char* k : {"early_z_killed", "hiz_killed", "hsr_killed", "fpk_killed", "lrz_killed"})
      o += "<td>" + int_str(p.value(k, json(0))) + "</td>";
    o += "</tr>";
  }
  return o + "</table>\n";
}

std::string utilisation_table(const ArchRun& a) {
  std::set<std::string> units;
  for (const json& p : a.stats["passes"])
    if (p.contains("units"))
      for (const auto& [u, v] : p["units"].items()) units.insert(u);
  if (units.empty()) return "<p>No unit figures (no architecture model).</p>";
  std::string o = "<table class=\"util\"><tr><th>pass</th>";
  for (const auto& u : units) o += "<th>" + esc(u) + "</th>";
  o += "</tr>";
  for (const json& p : a.stats["passes"]) {
    o += "<tr><td>" + esc(p.value("name", std::string())) + "</td>";
    for (const auto& u : units) {
      const double v = jnum(p, "units." + u + ".utilisation");
      char bg[32];
      std::snprintf(bg, sizeof bg, "rgba(225,87,89,%.2f)", std::clamp(v, 0.0, 1.0));
      o += std::string("<td style=\"background:") + bg + "\">" + num(100.0 * v, 0) + "%</td>";
    }
    o += "</tr>";
  }
  return o + "</table>\n";
}

std::string images_section(const RunFolder& r) {
  std::string o = "<div class=\"row\">";
  if (fs::exists(r.dir + "/frame.png")) o += img_tag(slurp(r.dir + "/frame.png"), "frame.png: the display image");
  if (fs::exists(r.dir + "/overdraw.png")) o += img_tag(slurp(r.dir + "/overdraw.png"), "overdraw.png: fragments shaded per pixel");
  o += "</div>\n";
  // Per effect: its last pass's targets (not depth), and its ray-traced reference.
  const json& st = r.archs[0].stats;
  std::string fx;
  if (st.contains("effects"))
    for (const json& e : st["effects"]) {
      const std::string name = e.value("name", std::string());
      if (name == "tonemap") continue;  // its output is frame.png
      std::string prefix = name;
      std::replace(prefix.begin(), prefix.end(), '-', '_');
      std::string last;
      for (const json& p : st["passes"]) {
        const std::string pn = p.value("name", std::string());
        if (pn.rfind(prefix, 0) == 0) last = pn;
      }
      std::vector<std::string> files;
      if (!last.empty() && fs::exists(r.dir + "/targets"))
        for (const auto& f : fs::directory_iterator(r.dir + "/targets")) {
          const std::string fn = f.path().filename().string();
          if (fn.rfind(last + ".", 0) == 0 && fn.find("depth") == std::string::npos) files.push_back(fn);
        }
      std::sort(files.begin(), files.end());
      for (const std::string& fn : files)
        fx += img_tag(exr_as_png(r.dir + "/targets/" + fn), name + ": targets/" + fn + " (clamped to 0..1)");
      const std::string ref = r.dir + "/reference/" + name + ".exr";
      if (fs::exists(ref)) fx += img_tag(exr_as_png(ref), name + ": reference/" + name + ".exr (ray-traced ground truth)");
    }
  if (!fx.empty()) o += "<h3>Effects</h3><div class=\"row\">" + fx + "</div>\n";
  return o;
}

std::string tiles_section(const ArchRun& a) {
  if (a.tiles.is_null() || !a.tiles.contains("passes")) return "<p>No tiles.json in " + esc(a.dir) + ".</p>";
  const uint32_t W = a.tiles.value("width", 0u), H = a.tiles.value("height", 0u);
  // The pass with the most binned primitives, and the one with the most cycles.
  const json* prim = nullptr;
  const json* cyc = nullptr;
  double best_p = -1, best_c = -1;
  for (const json& p : a.tiles["passes"]) {
    auto total = [](const json& m) {
      double s = 0;
      for (const json& v : m["values"]) s += v.get<double>();
      return s;
    };
    if (p.contains("primitives_per_tile") && total(p["primitives_per_tile"]) > best_p) best_p = total(p["primitives_per_tile"]), prim = &p;
    if (p.contains("cycles_per_tile") && total(p["cycles_per_tile"]) > best_c) best_c = total(p["cycles_per_tile"]), cyc = &p;
  }
  std::string o = "<div class=\"row\">";
  if (prim)
    o += "<figure>" + tile_map_svg((*prim)["primitives_per_tile"], W, H, "primitives per tile, pass " + (*prim)["name"].get<std::string>(), "primitives") + "</figure>";
  if (cyc)
    o += "<figure>" + tile_map_svg((*cyc)["cycles_per_tile"], W, H, "cycles per tile on its core, pass " + (*cyc)["name"].get<std::string>(), "cycles") + "</figure>";
  if (!prim && !cyc) o += "<p>No per-tile figures.</p>";
  return o + "</div>\n";
}

std::string side_by_side(const RunFolder& r) {
  std::vector<std::string> names;
  for (const ArchRun& a : r.archs)
    for (const json& p : a.stats["passes"])
      if (std::find(names.begin(), names.end(), p.value("name", std::string())) == names.end()) names.push_back(p.value("name", std::string()));
  std::string o = "<table><tr><th rowspan=\"2\">pass</th>";
  for (const ArchRun& a : r.archs) o += "<th colspan=\"3\">" + esc(a.arch) + "</th>";
  o += "</tr><tr>";
  for (size_t i = 0; i < r.archs.size(); ++i) o += "<th>time ms</th><th>DRAM bytes</th><th>bottleneck</th>";
  o += "</tr>";
  auto cells = [](const json* p) {
    if (!p) return std::string("<td>-</td><td>-</td><td>-</td>");
    return "<td>" + num(jnum(*p, "time_ms"), 4) + "</td><td>" + int_str(json(uint64_t(jnum(*p, "dram_read_bytes") + jnum(*p, "dram_write_bytes")))) +
           "</td><td>" + esc(p->value("bottleneck", std::string("-"))) + "</td>";
  };
  for (const std::string& n : names) {
    o += "<tr><td>" + esc(n) + "</td>";
    for (const ArchRun& a : r.archs) {
      const json* found = nullptr;
      for (const json& p : a.stats["passes"])
        if (p.value("name", std::string()) == n) found = &p;
      o += cells(found);
    }
    o += "</tr>";
  }
  o += "<tr class=\"total\"><td>frame</td>";
  for (const ArchRun& a : r.archs) o += cells(&a.stats["frame"]);
  o += "</tr></table>\n";
  std::vector<std::pair<std::string, double>> t, d;
  for (const ArchRun& a : r.archs) {
    t.push_back({a.arch, jnum(a.stats["frame"], "time_ms")});
    d.push_back({a.arch, (jnum(a.stats["frame"], "dram_read_bytes") + jnum(a.stats["frame"], "dram_write_bytes")) / 1e6});
  }
  o += "<div class=\"row\"><figure>" + bars_svg("frame time", t, "ms") + "</figure><figure>" + bars_svg("frame DRAM traffic", d, "MB") +
       "</figure></div>\n";
  return o;
}

std::string run_section(const RunFolder& r, int index) {
  std::ostringstream o;
  o << "<section id=\"run" << index << "\"><h2>Run " << esc(r.dir) << "</h2>\n";
  o << "<h3>Summary</h3>" << run_summary(r);
  o << "<h3>Frame per architecture</h3>" << frame_table(r);
  if (r.archs.size() > 1) o << "<h3>Architectures side by side</h3>" << side_by_side(r);
  o << "<h3>Images</h3>" << images_section(r);
  for (const ArchRun& a : r.archs) {
    o << "<h3>" << esc(a.arch) << ": passes</h3><div class=\"scroll\">" << pass_table(a) << "</div>";
    o << "<div class=\"row\"><figure>" << inline_svg(dram_bar_chart_svg(a.stats["passes"], "DRAM bytes per pass by category on " + a.arch))
      << "</figure><figure><h4>unit utilisation (busy / pass cycles)</h4>" << utilisation_table(a) << "</figure></div>";
    o << "<h4>" << esc(a.arch) << ": tile heat maps</h4>" << tiles_section(a);
  }
  o << "</section>\n";
  return o.str();
}

// ---- sweeps ----

struct SweepData {
  std::string dir;
  std::vector<std::string> grid_keys;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  // frame rows only
};

bool parse_number(const std::string& s, double& v) {
  if (s.empty()) return false;
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return end && *end == 0 && std::isfinite(v);
}

// Paths (scenes, media, arch files) by their file name in legends and axes.
std::string short_value(const std::string& v) {
  return v.find('/') == std::string::npos ? v : fs::path(v).filename().string();
}

// A figure against one swept parameter: a line per combination of the other parameters and the arch.
std::string sweep_plot_svg(const SweepData& s, const std::string& key, const std::string& figure) {
  const auto col = [&](const std::string& name) {
    return size_t(std::find(s.header.begin(), s.header.end(), name) - s.header.begin());
  };
  const size_t kc = col(key), fc = col(figure), ac = col("arch");
  if (kc >= s.header.size() || fc >= s.header.size()) return "";
  // x positions: numeric when every value is a number, otherwise categories in order of appearance.
  std::vector<std::string> xs;
  bool numeric = true;
  for (const auto& r : s.rows) {
    if (std::find(xs.begin(), xs.end(), r[kc]) == xs.end()) xs.push_back(r[kc]);
    double d;
    numeric = numeric && parse_number(r[kc], d);
  }
  if (numeric) std::sort(xs.begin(), xs.end(), [](const std::string& a, const std::string& b) { return std::stod(a) < std::stod(b); });
  std::map<std::string, std::vector<std::pair<double, double>>> series;
  double ymax = 0, xmin = 1e300, xmax = -1e300;
  for (const auto& r : s.rows) {
    std::string label = ac < r.size() ? r[ac] : "";
    for (const std::string& g : s.grid_keys)
      if (g != key && g != "arch") label += ", " + g + "=" + short_value(r[col(g)]);
    double x, y;
    if (numeric) parse_number(r[kc], x);
    else x = double(std::find(xs.begin(), xs.end(), r[kc]) - xs.begin());
    if (!parse_number(r[fc], y)) y = 0;
    series[label].push_back({x, y});
    ymax = std::max(ymax, y), xmin = std::min(xmin, x), xmax = std::max(xmax, x);
  }
  if (xmax <= xmin) xmax = xmin + 1;
  if (ymax <= 0) ymax = 1;
  const int W = 420, H = 220, L = 70, T = 24, B = 40;
  const int legend = int(series.size()) * 16;
  std::ostringstream o;
  o << "<svg width=\"" << W + L + 20 << "\" height=\"" << T + H + B + legend << "\" font-family=\"sans-serif\" font-size=\"11\">";
  o << "<text x=\"0\" y=\"14\" font-size=\"13\" font-weight=\"bold\">" << esc(figure) << " vs " << esc(key) << "</text>";
  o << "<line x1=\"" << L << "\" y1=\"" << T + H << "\" x2=\"" << L + W << "\" y2=\"" << T + H << "\" stroke=\"#333\"/>";
  o << "<line x1=\"" << L << "\" y1=\"" << T << "\" x2=\"" << L << "\" y2=\"" << T + H << "\" stroke=\"#333\"/>";
  for (int i = 0; i <= 4; ++i) {
    const double yv = ymax * i / 4.0;
    const int py = T + H - int(H * i / 4.0);
    o << "<text x=\"" << L - 4 << "\" y=\"" << py + 4 << "\" text-anchor=\"end\">" << num(yv, 2) << "</text>";
    o << "<line x1=\"" << L << "\" y1=\"" << py << "\" x2=\"" << L + W << "\" y2=\"" << py << "\" stroke=\"#ddd\"/>";
  }
  auto px = [&](double x) { return L + 20 + (x - xmin) / (xmax - xmin) * (W - 40); };
  for (size_t i = 0; i < xs.size(); ++i) {
    double x = numeric ? std::stod(xs[i]) : double(i);
    o << "<text x=\"" << num(px(x), 1) << "\" y=\"" << T + H + 15 << "\" text-anchor=\"middle\">" << esc(short_value(xs[i])) << "</text>";
  }
  static const char* colours[] = {"#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#b07aa1", "#76b7b2", "#edc948", "#ff9da7", "#9c755f", "#bab0ac"};
  int i = 0;
  for (auto& [label, pts] : series) {
    std::sort(pts.begin(), pts.end());
    const char* c = colours[i % 10];
    std::string path;
    for (const auto& [x, y] : pts) {
      const double X = px(x), Y = T + H - y / ymax * H;
      path += (path.empty() ? "M" : " L") + num(X, 1) + " " + num(Y, 1);
      o << "<circle cx=\"" << num(X, 1) << "\" cy=\"" << num(Y, 1) << "\" r=\"3\" fill=\"" << c << "\"><title>" << esc(label) << ": "
        << num(y) << "</title></circle>";
    }
    o << "<path d=\"" << path << "\" fill=\"none\" stroke=\"" << c << "\" stroke-width=\"1.5\"/>";
    const int ly = T + H + B + i * 16;
    o << "<rect x=\"" << L << "\" y=\"" << ly - 9 << "\" width=\"10\" height=\"10\" fill=\"" << c << "\"/><text x=\"" << L + 14 << "\" y=\""
      << ly << "\">" << esc(label) << "</text>";
    ++i;
  }
  o << "</svg>";
  return o.str();
}

std::string sweep_section(const std::string& dir, int index) {
  const json meta = load_json(dir + "/sweep.json");
  SweepData s;
  s.dir = dir;
  if (meta.contains("grid_keys"))
    for (const json& k : meta["grid_keys"]) s.grid_keys.push_back(k.get<std::string>());
  auto rows = read_csv(dir + "/sweep.csv");
  if (rows.empty()) throw InputError(dir + "/sweep.csv: empty");
  s.header = rows[0];
  const size_t pc = size_t(std::find(s.header.begin(), s.header.end(), "pass") - s.header.begin());
  if (pc >= s.header.size()) throw InputError(dir + "/sweep.csv: no \"pass\" column");
  for (size_t i = 1; i < rows.size(); ++i) {
    if (rows[i].size() != s.header.size()) throw InputError(dir + "/sweep.csv: row " + std::to_string(i + 1) + " has " +
                                                            std::to_string(rows[i].size()) + " fields, the header " +
                                                            std::to_string(s.header.size()));
    if (rows[i][pc] == "frame") s.rows.push_back(rows[i]);
  }
  std::ostringstream o;
  o << "<section id=\"sweep" << index << "\"><h2>Sweep " << esc(dir) << "</h2>";
  o << "<table class=\"kv\">" << kv_row("sweep file", esc(meta.value("sweep_file", std::string())));
  o << kv_row("points", std::to_string(meta.value("points", json::array()).size()));
  std::string keys;
  for (const auto& k : s.grid_keys) keys += (keys.empty() ? "" : ", ") + k;
  o << kv_row("swept", esc(keys)) << "</table>";
  // Frame rows as a table.
  std::vector<std::string> cols = {"point"};
  for (const auto& k : s.grid_keys) cols.push_back(k);
  cols.push_back("arch");
  const std::vector<std::string> figures = {"time_ms", "cycles", "dram_read_bytes", "dram_write_bytes", "energy_pj.dram",
                                            "energy_pj.onchip", "onchip.peak_occupancy_bytes", "onchip.tiles", "partial_renders", "overdraw"};
  o << "<h3>Frame figures per point</h3><div class=\"scroll\"><table><tr>";
  for (const auto& c : cols) o << "<th>" << esc(c) << "</th>";
  for (const auto& f : figures) o << "<th>" << esc(f) << "</th>";
  o << "</tr>";
  for (const auto& r : s.rows) {
    o << "<tr>";
    for (const auto& c : cols) {
      const size_t i = size_t(std::find(s.header.begin(), s.header.end(), c) - s.header.begin());
      o << "<td>" << (i < r.size() ? esc(r[i]) : "-") << "</td>";
    }
    for (const auto& f : figures) {
      const size_t i = size_t(std::find(s.header.begin(), s.header.end(), f) - s.header.begin());
      double v;
      std::string cell = "-";
      if (i < r.size()) {
        if (!parse_number(r[i], v)) cell = esc(r[i]);
        else if (v == std::floor(v) && std::fabs(v) < 9e15) cell = int_str(json(int64_t(v)));
        else cell = num(v);
      }
      o << "<td>" << cell << "</td>";
    }
    o << "</tr>";
  }
  o << "</table></div>";
  o << "<h3>Figures against each swept parameter</h3>";
  for (const auto& k : s.grid_keys) {
    o << "<h4>" << esc(k) << "</h4><div class=\"row\">";
    for (const auto& f : figures)
      if (std::find(s.header.begin(), s.header.end(), f) != s.header.end()) o << "<figure>" << sweep_plot_svg(s, k, f) << "</figure>";
    o << "</div>";
  }
  o << "</section>\n";
  return o.str();
}

const char* kStyle = R"(body{font-family:sans-serif;margin:20px;color:#222;max-width:1500px}
h1{font-size:22px}h2{font-size:19px;border-bottom:2px solid #4e79a7;padding-bottom:3px;margin-top:32px}
h3{font-size:16px;margin-top:20px}h4{font-size:14px;margin:10px 0 4px}
table{border-collapse:collapse;font-size:12px;margin:6px 0}th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#eef2f7}td{white-space:nowrap}td:first-child,th:first-child{text-align:left}table.kv th{text-align:left}table.kv td{text-align:left}
tr.total td{font-weight:bold}.row{display:flex;flex-wrap:wrap;gap:18px;align-items:flex-start}
figure{margin:4px}figcaption{font-size:12px;color:#555}img{width:420px;max-width:100%;image-rendering:pixelated;border:1px solid #ccc}
.scroll{overflow-x:auto}nav a{margin-right:12px}
)";

// Sets the title when every image decoded and every chart is there: what the browser test reads.
const char* kScript = R"(<script>
window.addEventListener('load', function () {
  var bad = [];
  document.querySelectorAll('img').forEach(function (i) { if (!i.complete || i.naturalWidth === 0) bad.push(i.alt); });
  var svgs = document.querySelectorAll('svg').length;
  if (window.tesseraErrors.length) bad.push('script errors: ' + window.tesseraErrors.join('; '));
  document.title = bad.length ? 'tessera report: broken: ' + bad.join(', ') : 'tessera report: ok, ' +
    document.images.length + ' images, ' + svgs + ' charts';
});
</script>)";

}  // namespace

std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path + ": cannot be read");
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> row;
  std::string field;
  bool quoted = false, any = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') field += '"', ++i;
      else if (c == '"') quoted = false;
      else field += c;
    } else if (c == '"') {
      quoted = true, any = true;
    } else if (c == ',') {
      row.push_back(field), field.clear(), any = true;
    } else if (c == '\n') {
      row.push_back(field), field.clear();
      rows.push_back(std::move(row)), row.clear();
      any = false;
    } else if (c != '\r') {
      field += c, any = true;
    }
  }
  if (quoted) throw InputError(path + ": unterminated quoted field");
  if (any || !field.empty()) row.push_back(field), rows.push_back(row);
  return rows;
}

void write_html_report(const std::vector<std::string>& dirs, const std::string& out_html) {
  if (dirs.empty()) throw InputError("report: give at least one run or sweep folder");
  std::vector<std::string> sections, nav;
  int i = 0;
  for (const std::string& d : dirs) {
    if (!fs::is_directory(d)) throw InputError("report: " + d + ": no such folder");
    if (fs::exists(d + "/sweep.csv") && fs::exists(d + "/sweep.json")) {
      sections.push_back(sweep_section(d, i));
      nav.push_back("<a href=\"#sweep" + std::to_string(i) + "\">sweep " + esc(d) + "</a>");
    } else if (is_run_folder(d)) {
      sections.push_back(run_section(load_run(d), i));
      nav.push_back("<a href=\"#run" + std::to_string(i) + "\">run " + esc(d) + "</a>");
    } else {
      throw InputError("report: " + d + ": not a run folder (no stats.json or <arch>/stats.json) nor a sweep folder (no sweep.csv)");
    }
    ++i;
  }
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>tessera report</title>"
    << "<script>window.tesseraErrors = []; window.addEventListener('error', function (e) { "
       "window.tesseraErrors.push(String(e.message || (e.target && (e.target.alt || e.target.tagName)))); }, true);</script><style>" << kStyle
    << "</style></head><body>\n<h1>Tessera report</h1><nav>";
  for (const auto& n : nav) o << n;
  o << "</nav>\n";
  for (const auto& s : sections) o << s;
  o << "<p style=\"font-size:11px;color:#777\">Written by tessera " << kVersion
    << ". Times and bytes come from each architecture's model (docs/arch-models.md); images from the functional pipeline.</p>\n"
    << kScript << "\n</body></html>\n";
  // Temporary name, then rename: no half-written report.
  const fs::path out(out_html);
  if (out.has_parent_path() && !fs::is_directory(out.parent_path()))
    throw InputError("report: --out " + out_html + ": folder " + out.parent_path().string() + " does not exist");
  const std::string tmp = out_html + ".tmp-report";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw InputError("report: --out " + out_html + ": cannot be written");
    const std::string text = o.str();
    f.write(text.data(), std::streamsize(text.size()));
    if (!f) {
      fs::remove(tmp);
      throw InputError("report: --out " + out_html + ": write failed");
    }
  }
  fs::rename(tmp, out_html);
}

}  // namespace tessera
