// Loading architecture descriptions: TOML (toml++) parsed strictly against the parameter declarations,
// presets resolved through their `inherits` chain, cross-field checks on the result.
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "config.h"
#include "presets_embedded.h"
#include "sim/common.h"

namespace tessera {

namespace {

const EmbeddedPreset* find_embedded(const std::string& name) {
  for (size_t i = 0; i < kEmbeddedPresetCount; ++i)
    if (name == kEmbeddedPresets[i].name) return &kEmbeddedPresets[i];
  return nullptr;
}

// Which model kinds read a parameter (arch/model_imr.cpp, model_tbr.cpp, model_common.cpp): the ROP caches
// only the IMR; tiling, GMEM, binning, FPK/LRZ and transaction elimination only the tilers. Everything else
// is read by every kind. An entry ending in '.' covers its whole table.
struct Usage {
  const char* key;
  uint8_t kinds;
};
const Usage kUsage[] = {
    {"tile.", kKindTilers},
    {"gmem.", kKindTilers},
    {"geometry.mode", kKindTilers},
    {"geometry.tiler", kKindTilers},
    {"geometry.tiler_primitives_per_clk", kKindTilers},
    {"geometry.parameter_buffer_bytes", kKindTilers},
    {"geometry.varying_bytes_per_component", kKindTilers},
    {"hsr.fpk_kill_fraction", kKindTilers},
    {"hsr.fpk_queue_depth", kKindTilers},
    {"hsr.lrz_block_px", kKindTilers},
    {"compression.transaction_elimination", kKindTilers},
    {"compression.te_block_px", kKindTilers},
    {"compression.te_signature_bytes", kKindTilers},
    {"cache.colour_bytes", kKindImr},
    {"cache.depth_bytes", kKindImr},
    {"cache.rop_partitions", kKindImr},
    {"cache.rop_line_bytes", kKindImr},
    {"cache.rop_ways", kKindImr},
};

// Parameters that were replaced: still accepted, with one warning naming the replacement.
struct Deprecation {
  const char* key;
  const char* replacement;
};
const Deprecation kDeprecated[] = {
    {"hsr.fpk_kill_fraction", "hsr.fpk_queue_depth (FPK kills what a later opaque quad covers while it is queued)"},
};

void warn_to_stderr(const std::string& line) { std::fprintf(stderr, "tessera: warning: %s\n", line.c_str()); }
ArchWarningSink g_warning_sink = &warn_to_stderr;

void warn_deprecated(const ParamSpec& spec, const std::string& loc) {
  g_warning_sink(loc + ": " + spec.key + " is deprecated; use " + spec.deprecated);
}

std::string table_keys_hint(const std::string& key) {
  const std::string table = key.substr(0, key.find('.'));
  std::string same_table;
  for (const ParamSpec& p : arch_params())
    if (p.key.rfind(table + ".", 0) == 0) same_table += (same_table.empty() ? "" : ", ") + p.key;
  return same_table.empty() ? " (no parameters in [" + table + "])" : " (in [" + table + "]: " + same_table + ")";
}

std::string where(const std::string& source, const toml::source_region& r) {
  return source + ":" + std::to_string(r.begin.line);
}

ParamValue default_value(const ParamSpec& p) {
  switch (p.type) {
    case ParamType::Int: return int64_t(std::stoll(p.default_value));
    case ParamType::Float: return std::stod(p.default_value);
    case ParamType::Bool: return p.default_value == "true";
    case ParamType::Choice: return p.default_value;
  }
  return int64_t(0);
}

std::string known_presets() {
  std::string s;
  for (const PresetInfo& p : arch_presets())
    if (!p.abstract) s += (s.empty() ? "" : ", ") + p.name;
  return s;
}

std::string format_value(const ParamValue& v) {
  if (auto i = std::get_if<int64_t>(&v)) return std::to_string(*i);
  if (auto d = std::get_if<double>(&v)) {
    std::ostringstream o;
    o << *d;
    return o.str();
  }
  if (auto b = std::get_if<bool>(&v)) return *b ? "true" : "false";
  return std::get<std::string>(v);
}

// Reads one value of a declared parameter, checking type and range.
ParamValue read_value(const ParamSpec& spec, const toml::node& node, const std::string& loc) {
  auto bad = [&](const std::string& why) { return InputError(loc + ": " + spec.key + ": " + why); };
  switch (spec.type) {
    case ParamType::Int: {
      auto v = node.value_exact<int64_t>();
      if (!v) throw bad("expected an integer");
      if (double(*v) < spec.min || double(*v) > spec.max)
        throw bad(std::to_string(*v) + " is outside " + format_value(int64_t(spec.min)) + ".." + format_value(int64_t(spec.max)) +
                  (spec.unit.empty() ? "" : " " + spec.unit));
      return *v;
    }
    case ParamType::Float: {
      std::optional<double> v;
      if (node.is_floating_point()) v = node.value_exact<double>();
      else if (node.is_integer()) v = double(*node.value_exact<int64_t>());
      if (!v) throw bad("expected a number");
      if (!std::isfinite(*v) || *v < spec.min || *v > spec.max) {
        std::ostringstream o;
        o << *v << " is outside " << spec.min << ".." << spec.max << (spec.unit.empty() ? "" : " " + spec.unit);
        throw bad(o.str());
      }
      return *v;
    }
    case ParamType::Bool: {
      auto v = node.value_exact<bool>();
      if (!v) throw bad("expected true or false");
      return *v;
    }
    case ParamType::Choice: {
      auto v = node.value_exact<std::string>();
      std::string all;
      for (const auto& c : spec.choices) all += (all.empty() ? "" : ", ") + c;
      if (!v) throw bad("expected one of " + all);
      if (std::find(spec.choices.begin(), spec.choices.end(), *v) == spec.choices.end())
        throw bad("'" + *v + "' is not one of " + all);
      return *v;
    }
  }
  throw bad("unknown parameter type");
}

struct Loaded {
  ArchConfig config;  // set_at: key -> "file:line" of the most derived setting
};

Loaded load_impl(const std::string& text, const std::string& source, const std::string& name, std::set<std::string>& seen);

Loaded load_named(const std::string& name_or_file, std::set<std::string>& seen) {
  if (seen.count(name_or_file)) throw InputError("--arch: presets inherit in a cycle through '" + name_or_file + "'");
  seen.insert(name_or_file);
  if (const EmbeddedPreset* p = find_embedded(name_or_file))
    return load_impl(p->toml, std::string(p->name) + ".toml (built-in)", p->name, seen);
  const std::filesystem::path path(name_or_file);
  if (path.extension() != ".toml")
    throw InputError("--arch: unknown architecture '" + name_or_file + "' (presets: " + known_presets() +
                     "; or a path to a .toml file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(name_or_file + ": cannot read the architecture file");
  std::stringstream ss;
  ss << in.rdbuf();
  return load_impl(ss.str(), name_or_file, path.stem().string(), seen);
}

Loaded load_impl(const std::string& text, const std::string& source, const std::string& name, std::set<std::string>& seen) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::string what(e.description());
    for (char& c : what)
      if (c == '\n') c = ' ';
    throw InputError(source + ":" + std::to_string(e.source().begin.line) + ": " + what);
  }
  std::string inherits, description;
  bool abstract = false;
  if (const toml::node* pn = root.get("preset")) {
    const toml::table* pt = pn->as_table();
    if (!pt) throw InputError(where(source, pn->source()) + ": [preset] must be a table");
    for (const auto& [k, v] : *pt) {
      const std::string key(k.str());
      const std::string loc = where(source, v.source());
      if (key == "inherits") {
        if (!v.is_string()) throw InputError(loc + ": preset.inherits: expected a preset name or .toml path");
        inherits = *v.value<std::string>();
      } else if (key == "description") {
        if (!v.is_string()) throw InputError(loc + ": preset.description: expected a string");
        description = *v.value<std::string>();
      } else if (key == "abstract") {
        if (!v.is_boolean()) throw InputError(loc + ": preset.abstract: expected true or false");
        abstract = *v.value<bool>();
      } else {
        throw InputError(loc + ": unknown key 'preset." + key + "' (valid: inherits, description, abstract)");
      }
    }
  }

  Loaded out;
  if (!inherits.empty()) {
    // A file's relative `inherits` path is relative to that file.
    std::string base = inherits;
    if (!find_embedded(inherits) && std::filesystem::path(inherits).is_relative() && !find_embedded(name))
      base = (std::filesystem::path(source).parent_path() / inherits).string();
    out = load_named(base, seen);
  } else if (name != "base") {
    // Everything inherits from the declared defaults; "base" is that root.
    std::set<std::string> fresh;
    out = load_named("base", fresh);
  } else {
    for (const ParamSpec& p : arch_params()) {
      out.config.values[p.key] = default_value(p);
      out.config.set_by[p.key] = "default";
    }
  }
  out.config.name = name;
  out.config.description = description;
  out.config.chain.insert(out.config.chain.begin(), source);

  for (const auto& [tk, tv] : root) {
    const std::string table(tk.str());
    if (table == "preset") continue;
    const toml::table* t = tv.as_table();
    // The [preset] keys written at the top level: say where they belong.
    if (!t && (table == "inherits" || table == "description" || table == "abstract"))
      throw InputError(where(source, tv.source()) + ": '" + table + "' belongs in the [preset] table: [preset] " + table +
                       " = ...");
    if (!t) throw InputError(where(source, tv.source()) + ": '" + table + "' must be a table of parameters, e.g. [" + table + "]");
    for (const auto& [k, v] : *t) {
      const std::string key = table + "." + std::string(k.str());
      const std::string loc = where(source, v.source());
      const ParamSpec* spec = find_param(key);
      if (!spec) throw InputError(loc + ": unknown parameter '" + key + "'" + table_keys_hint(key));
      out.config.values[key] = read_value(*spec, v, loc);
      out.config.set_by[key] = source;
      out.config.set_at[key] = loc;
      if (!spec->deprecated.empty()) warn_deprecated(*spec, loc);
    }
  }
  (void)abstract;
  return out;
}

// Combinations that no GPU has, and values a driver rule cannot work with; each error names the key and
// where it was set. Tiler-only parameters are checked only on tilers (an IMR does not read them).
void check_consistency(const ArchConfig& c) {
  auto at = [&](const std::string& key) {
    auto it = c.set_at.find(key);
    return it != c.set_at.end() ? it->second : std::string("(default)");
  };
  auto num = [&](const std::string& key) { return key + " = " + std::to_string(c.i(key)); };
  const std::string kind = c.s("model.kind");
  if (c.s("hsr.mode") == "hsr" && kind != "tbdr")
    throw InputError(at("hsr.mode") + ": hsr.mode = 'hsr' (order-independent HSR) needs model.kind = 'tbdr'");
  if ((c.s("hsr.mode") == "lrz" || c.s("hsr.mode") == "fpk") && kind == "imr")
    throw InputError(at("hsr.mode") + ": hsr.mode = '" + c.s("hsr.mode") + "' is a tiler mechanism; model.kind is 'imr'");
  if (kind == "imr") return;
  if (const int64_t v = c.i("geometry.varying_bytes_per_component"); v != 2 && v != 4)
    throw InputError(at("geometry.varying_bytes_per_component") + ": " + num("geometry.varying_bytes_per_component") +
                     ": varyings are stored as fp16 (2) or fp32 (4)");
  const std::string sizing = c.s("tile.sizing");
  if (sizing == "turnip" && c.i("gmem.bytes") == 0)
    throw InputError(at("tile.sizing") + ": tile.sizing = 'turnip' needs gmem.bytes > 0");
  if (c.b("gmem.sysmem_autotune") && c.i("gmem.bytes") == 0)
    throw InputError(at("gmem.sysmem_autotune") + ": gmem.sysmem_autotune needs gmem.bytes > 0");
  for (const char* key : {"tile.width_px", "tile.height_px"})
    if (c.i(key) % 2) throw InputError(at(key) + ": " + num(key) + ": tiles hold whole 2x2 quads, use an even size");
  const int64_t tib = c.i("tile.buffer_bytes");
  // pan_props.c: the tile buffer is a power of two of at least 2 KiB (its half, the budget, at least 1 KiB).
  if (sizing == "panfrost" && (tib < 2048 || (tib & (tib - 1)) != 0))
    throw InputError(at("tile.buffer_bytes") + ": " + num("tile.buffer_bytes") +
                     ": Panfrost's tile buffer is a power of two of at least 2048 B");
  if (sizing == "panfrost" && c.i("tile.width_px") * c.i("tile.height_px") < 16)
    throw InputError(at("tile.width_px") + ": tile.width_px x tile.height_px must allow the 4x4 px smallest Mali tile");
  // agx_tilebuffer.c: 16x16 px is the smallest tile; one 8-byte sample of it must fit.
  if (sizing == "asahi" && (c.i("tile.width_px") < 16 || c.i("tile.height_px") < 16))
    throw InputError(at(c.i("tile.width_px") < 16 ? "tile.width_px" : "tile.height_px") +
                     ": tile.sizing = 'asahi' tiles are 32x32, 32x16 or 16x16 px: tile.width_px and tile.height_px must be >= 16");
  if (sizing == "asahi" && tib < 16 * 16 * 8)
    throw InputError(at("tile.buffer_bytes") + ": " + num("tile.buffer_bytes") + ": an Asahi tile buffer holds at least 16x16 px of 8 B");
  if (c.i("gmem.bytes") > 0) {
    const double full = double(c.i("gmem.bytes")) - double(c.i("gmem.ccu_count")) * double(c.i("gmem.vpc_attr_buf_bytes"));
    const double avoid_ccu = full - double(c.i("gmem.ccu_count")) * 65536.0 * c.f("gmem.ccu_reserved_fraction");
    if (avoid_ccu <= 0)
      throw InputError(at("gmem.bytes") + ": " + num("gmem.bytes") +
                       " leaves nothing after the VPC attribute buffers and the CCU colour cache");
  }
}

}  // namespace

int64_t ArchConfig::i(const std::string& key) const {
  auto it = values.find(key);
  TESSERA_CHECK(it != values.end() && std::holds_alternative<int64_t>(it->second), "integer parameter " + key);
  return std::get<int64_t>(it->second);
}
double ArchConfig::f(const std::string& key) const {
  auto it = values.find(key);
  TESSERA_CHECK(it != values.end(), "parameter " + key);
  if (auto d = std::get_if<double>(&it->second)) return *d;
  TESSERA_CHECK(std::holds_alternative<int64_t>(it->second), "numeric parameter " + key);
  return double(std::get<int64_t>(it->second));
}
bool ArchConfig::b(const std::string& key) const {
  auto it = values.find(key);
  TESSERA_CHECK(it != values.end() && std::holds_alternative<bool>(it->second), "boolean parameter " + key);
  return std::get<bool>(it->second);
}
const std::string& ArchConfig::s(const std::string& key) const {
  auto it = values.find(key);
  TESSERA_CHECK(it != values.end() && std::holds_alternative<std::string>(it->second), "choice parameter " + key);
  return std::get<std::string>(it->second);
}

nlohmann::json ArchConfig::to_json() const {
  nlohmann::json params = nlohmann::json::object();
  for (const ParamSpec& p : arch_params()) {
    nlohmann::json v;
    const ParamValue& pv = values.at(p.key);
    std::visit([&](const auto& x) { v["value"] = x; }, pv);
    v["unit"] = p.unit;
    v["doc"] = p.doc;
    v["set_by"] = set_by.at(p.key);
    params[p.key] = v;
  }
  nlohmann::json j = {{"name", name}, {"description", description}, {"chain", chain}, {"parameters", params}};
  if (!unused.empty()) {
    nlohmann::json u = nlohmann::json::array();
    for (const UnusedParam& p : unused)
      u.push_back({{"key", p.key}, {"value", p.value}, {"set_by", p.set_by}, {"used_by", kinds_string(find_param(p.key)->kinds)}});
    j["unused"] = u;
  }
  return j;
}

std::vector<PresetInfo> arch_presets() {
  std::vector<PresetInfo> out;
  for (size_t i = 0; i < kEmbeddedPresetCount; ++i) {
    PresetInfo info;
    info.name = kEmbeddedPresets[i].name;
    try {
      toml::table t = toml::parse(kEmbeddedPresets[i].toml, info.name);
      info.description = t["preset"]["description"].value_or(std::string());
      info.abstract = t["preset"]["abstract"].value_or(false);
    } catch (const toml::parse_error&) {
      throw InternalError("built-in preset " + info.name + " does not parse");
    }
    out.push_back(info);
  }
  return out;
}

ArchConfig load_arch(const std::string& name_or_file) {
  std::set<std::string> seen;
  Loaded l = load_named(name_or_file, seen);
  check_consistency(l.config);
  return l.config;
}

std::vector<ArchConfig> load_arch_list(const std::string& list) {
  std::vector<ArchConfig> archs;
  for (size_t start = 0; start <= list.size();) {
    const size_t comma = std::min(list.find(',', start), list.size());
    const std::string one = list.substr(start, comma - start);
    if (one.empty()) throw InputError("--arch: empty architecture name in '" + list + "'");
    archs.push_back(load_arch(one));
    for (size_t i = 0; i + 1 < archs.size(); ++i)
      if (archs[i].name == archs.back().name) throw InputError("--arch: '" + one + "' is listed twice");
    start = comma + 1;
  }
  return archs;
}

ArchConfig load_arch_text(const std::string& toml_text, const std::string& source_name) {
  std::set<std::string> seen;
  Loaded l = load_impl(toml_text, source_name, std::filesystem::path(source_name).stem().string(), seen);
  check_consistency(l.config);
  return l.config;
}

uint8_t kind_bit(const std::string& model_kind) {
  if (model_kind == "imr") return kKindImr;
  if (model_kind == "tbr") return kKindTbr;
  if (model_kind == "tbdr") return kKindTbdr;
  throw InternalError("unknown model.kind " + model_kind);
}

std::string kinds_string(uint8_t kinds) {
  if ((kinds & kKindAll) == kKindAll) return "all";
  std::string s;
  for (auto [bit, name] : {std::pair{kKindImr, "imr"}, {kKindTbr, "tbr"}, {kKindTbdr, "tbdr"}})
    if (kinds & bit) s += (s.empty() ? "" : ", ") + std::string(name);
  return s;
}

std::vector<ParamSpec> annotate_params(std::vector<ParamSpec> params) {
  for (ParamSpec& p : params) {
    for (const Usage& u : kUsage) {
      const std::string k = u.key;
      if (k.back() == '.' ? p.key.rfind(k, 0) == 0 : p.key == k) p.kinds = u.kinds;
    }
    for (const Deprecation& d : kDeprecated)
      if (p.key == d.key) p.deprecated = d.replacement;
  }
  return params;
}

ArchWarningSink set_arch_warning_sink(ArchWarningSink sink) {
  ArchWarningSink old = g_warning_sink;
  g_warning_sink = sink ? sink : &warn_to_stderr;
  return old;
}

std::vector<ArchSet> parse_arch_sets(const std::vector<std::string>& sets) {
  std::vector<ArchSet> out;
  for (const std::string& s : sets) {
    const size_t eq = s.find('=');
    if (s.find_first_of("\n\r") != std::string::npos) {
      std::string shown = s;  // the message stays one line whatever was typed
      for (char& c : shown)
        if (c == '\n' || c == '\r') c = ' ';
      throw InputError("--arch-set " + shown + ": KEY=VALUE must be one line");
    }
    if (eq == std::string::npos || eq == 0) throw InputError("--arch-set: expected KEY=VALUE, got '" + s + "'");
    ArchSet a;
    a.key = s.substr(0, eq);
    a.text = s.substr(eq + 1);
    const std::string loc = "--arch-set " + s;
    const ParamSpec* spec = find_param(a.key);
    if (!spec) throw InputError(loc + ": unknown parameter '" + a.key + "'" + table_keys_hint(a.key));
    for (const ArchSet& prev : out)
      if (prev.key == a.key) throw InputError(loc + ": " + a.key + " is set twice (first to '" + prev.text + "')");
    // The value is a TOML scalar, read exactly like the same key in a file; a choice may be typed bare.
    std::string value = a.text;
    if (spec->type == ParamType::Choice && !value.empty() && value.front() != '"' && value.front() != '\'')
      value = "\"" + value + "\"";
    toml::table t;
    bool parsed = !a.text.empty();
    if (parsed) {
      try {
        const std::string doc = "v = " + value;
        t = toml::parse(std::string_view(doc), std::string_view("--arch-set"));
      } catch (const toml::parse_error&) {
        parsed = false;
      }
    }
    if (!parsed || t.size() != 1 || !t.get("v")) {
      static const char* kExpected[] = {"an integer", "a number", "true or false", "one of its choices"};
      std::string what = kExpected[int(spec->type)];
      if (spec->type == ParamType::Choice) {
        what = "one of ";
        for (size_t i = 0; i < spec->choices.size(); ++i) what += (i ? ", " : "") + spec->choices[i];
      }
      throw InputError(loc + ": " + a.key + ": expected " + what);
    }
    a.value = read_value(*spec, *t.get("v"), loc);
    if (!spec->deprecated.empty()) warn_deprecated(*spec, loc);
    out.push_back(std::move(a));
  }
  return out;
}

void apply_arch_sets(ArchConfig& arch, const std::vector<ArchSet>& sets) {
  if (sets.empty()) return;
  auto set = [&](const ArchSet& s) {
    arch.values[s.key] = s.value;
    arch.set_by[s.key] = "--arch-set";
    arch.set_at[s.key] = "--arch-set " + s.key + "=" + s.text;
  };
  // model.kind first: whether another key is read depends on the kind it ends up with.
  for (const ArchSet& s : sets)
    if (s.key == "model.kind") set(s);
  const uint8_t kind = kind_bit(arch.s("model.kind"));
  for (const ArchSet& s : sets) {
    if (s.key == "model.kind") continue;
    if (find_param(s.key)->kinds & kind) set(s);
    else arch.unused.push_back({s.key, s.text, "--arch-set"});
  }
  try {
    check_consistency(arch);
  } catch (const InputError& e) {
    throw InputError("--arch-set on " + arch.name + ": " + e.what());
  }
}

}  // namespace tessera
