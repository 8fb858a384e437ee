// Architecture descriptions: every parameter is declared once (type, unit, default, range, one-line doc);
// presets are TOML data that inherit from a base and override; a user's own .toml file may inherit from
// any preset. Unknown or mistyped keys, impossible values and inconsistent combinations are InputErrors
// naming the key, the file and the line.
#pragma once
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <variant>
#include <vector>

namespace tessera {

enum class ParamType : uint8_t { Int, Float, Bool, Choice };

struct ParamSpec {
  std::string key;         // "table.name", e.g. "dram.bandwidth_gbps"
  ParamType type;
  std::string unit;        // "" for unitless
  std::string default_value;
  double min = 0.0, max = 0.0;          // inclusive range for Int and Float
  std::vector<std::string> choices;     // for Choice
  std::string doc;
};

// The one declaration of every architecture parameter.
const std::vector<ParamSpec>& arch_params();
const ParamSpec* find_param(const std::string& key);

using ParamValue = std::variant<int64_t, double, bool, std::string>;

struct ArchConfig {
  std::string name;                  // preset name or file stem
  std::string description;
  std::vector<std::string> chain;    // sources, most derived first: "mali-g710-like (built-in)", "tbr-base (built-in)"
  std::map<std::string, ParamValue> values;       // every declared parameter, resolved
  std::map<std::string, std::string> set_by;      // key -> source that set it ("default" if none did)

  int64_t i(const std::string& key) const;
  double f(const std::string& key) const;        // Int or Float parameters
  bool b(const std::string& key) const;
  const std::string& s(const std::string& key) const;  // Choice parameters
  // {"name", "description", "chain", "parameters": {key: {"value", "unit", "doc", "set_by"}}}
  nlohmann::json to_json() const;
};

struct PresetInfo {
  std::string name, description;
  bool abstract = false;  // a base for other presets, not a GPU of its own
};

// Built-in presets (embedded in the binary), in a stable order.
std::vector<PresetInfo> arch_presets();
// A built-in preset name, or a path to a .toml file. Throws InputError with file and line on bad input.
ArchConfig load_arch(const std::string& name_or_file);
// A comma-separated list of presets or files (--arch a,b,c); empty entries and repeats are InputErrors.
std::vector<ArchConfig> load_arch_list(const std::string& list);
// Parses TOML text as if it were the file `source_name` (for tests and embedded presets).
ArchConfig load_arch_text(const std::string& toml_text, const std::string& source_name);

}  // namespace tessera
