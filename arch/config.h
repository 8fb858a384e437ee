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

// Which model kinds read a parameter (a bit per model.kind); a parameter set on an architecture whose kind
// does not read it is reported as unused, not rejected.
enum ParamKinds : uint8_t { kKindImr = 1, kKindTbr = 2, kKindTbdr = 4, kKindTilers = 6, kKindAll = 7 };
uint8_t kind_bit(const std::string& model_kind);
std::string kinds_string(uint8_t kinds);  // "all", "imr", "tbr, tbdr", ...

struct ParamSpec {
  std::string key;         // "table.name", e.g. "dram.bandwidth_gbps"
  ParamType type;
  std::string unit;        // "" for unitless
  std::string default_value;
  double min = 0.0, max = 0.0;          // inclusive range for Int and Float
  std::vector<std::string> choices;     // for Choice
  std::string doc;
  uint8_t kinds = kKindAll;  // model kinds that read it
  std::string deprecated{};  // non-empty: still accepted, with one warning naming this replacement
};

// The one declaration of every architecture parameter.
const std::vector<ParamSpec>& arch_params();
const ParamSpec* find_param(const std::string& key);
// Adds which model kinds read each parameter and the deprecations (arch/config.cpp keeps those tables, so
// the declarations in arch/params.cpp stay one entry each).
std::vector<ParamSpec> annotate_params(std::vector<ParamSpec> params);

using ParamValue = std::variant<int64_t, double, bool, std::string>;

// A value set for a parameter the architecture's model kind does not read (config.json "unused").
struct UnusedParam {
  std::string key, value, set_by;
};

struct ArchConfig {
  std::string name;                  // preset name or file stem
  std::string description;
  std::vector<std::string> chain;    // sources, most derived first: "mali-g710-like (built-in)", "tbr-base (built-in)"
  std::map<std::string, ParamValue> values;       // every declared parameter, resolved
  std::map<std::string, std::string> set_by;      // key -> source that set it ("default" if none did)
  std::map<std::string, std::string> set_at;      // key -> "file:line" or "--arch-set K=V" (for error messages)
  std::vector<UnusedParam> unused;                // --arch-set values this kind does not read

  int64_t i(const std::string& key) const;
  double f(const std::string& key) const;        // Int or Float parameters
  bool b(const std::string& key) const;
  const std::string& s(const std::string& key) const;  // Choice parameters
  // {"name", "description", "chain", "parameters": {key: {"value", "unit", "doc", "set_by"}}}, plus
  // "unused": [{"key", "value", "set_by", "used_by"}] when some --arch-set value is not read by this kind.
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
// --arch-set KEY=VALUE (repeatable): each checked like a TOML key of that name (unknown key, wrong type, out of
// range, bad choice, a key given twice: InputError naming the key and value). Values are TOML scalars; a
// choice may be given bare (hsr.mode=fpk) or quoted. A deprecated key prints its one warning here.
struct ArchSet {
  std::string key, text;  // as typed
  ParamValue value;
};
std::vector<ArchSet> parse_arch_sets(const std::vector<std::string>& sets);
// Overrides the parameters of one architecture (set_by "--arch-set"); keys its model kind does not read go to
// `unused` instead. The result is checked for consistency again (InputError naming the key and value).
void apply_arch_sets(ArchConfig& arch, const std::vector<ArchSet>& sets);

// Where deprecation warnings go (default: one line on stderr, "tessera: warning: ..."); tests replace it.
using ArchWarningSink = void (*)(const std::string& line);
ArchWarningSink set_arch_warning_sink(ArchWarningSink sink);

// Parses TOML text as if it were the file `source_name` (for tests and embedded presets).
ArchConfig load_arch_text(const std::string& toml_text, const std::string& source_name);

}  // namespace tessera
