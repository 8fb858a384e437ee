// `tessera sweep`: a TOML grid of `tessera run` points, run locally in parallel or as a Slurm job array,
// resumable, merged into sweep.csv and report.html. Layout of the output folder (docs/report.md):
//   sweep.json                 the points and their parameters (written first)
//   points/NNNN/point.json     one point's parameters and its `tessera run` arguments
//   points/NNNN/run/           the run's output folder
//   points/NNNN/log.txt        the run's stdout and stderr
//   points/NNNN/done           written last, after the run succeeded: the point is finished
//   sweep.csv, report.html     the merge
//   slurm/                     with --slurm: the batch scripts and the tasks' logs
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>
#include <toml++/toml.h>

#include "analysis/html_report.h"
#include "arch/config.h"
#include "cmd_report.h"
#include "sim/common.h"

extern char** environ;

namespace tessera {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct SweepSpec {
  std::string file;                                        // as given
  fs::path base;                                           // the sweep file's folder: relative paths start here
  std::vector<std::pair<std::string, std::string>> run;    // [run] flag -> value (arch joined with commas)
  std::vector<std::string> sets, arch_sets;                // [run] set = [...], arch-set = [...]
  bool reference = false;
  std::vector<std::pair<std::string, std::vector<std::string>>> grid;  // [grid], keys sorted
  // [[points]] instead of [grid]: each point's keys (the union of keys is in `grid`, without values).
  std::vector<std::map<std::string, std::string>> list;
};

struct Point {
  int index = 0;
  std::vector<std::string> values;  // one per grid key
  std::vector<std::string> args;    // `tessera run` arguments without --out
  std::string arch;                 // the --arch list of this point
};

// Flags of `tessera run` a sweep may give, by long name without dashes.
const std::set<std::string> kStringFlags = {"scene", "workload", "effects", "media", "eye", "target", "up", "arch"};
const std::set<std::string> kIntFlags = {"width", "height", "lights", "frames", "threads", "camera"};
const std::set<std::string> kFloatFlags = {"fps", "fovy", "near", "far"};
const std::set<std::string> kPathFlags = {"scene", "media"};

std::string loc(const SweepSpec& s, const toml::node& n) {
  return s.file + ":" + std::to_string(n.source().begin.line);
}

std::string scalar_text(const SweepSpec& s, const toml::node& n, const std::string& key) {
  if (auto v = n.as_string()) return v->get();
  if (auto v = n.as_integer()) return std::to_string(v->get());
  if (auto v = n.as_floating_point()) return json(v->get()).dump();
  if (auto v = n.as_boolean()) return v->get() ? "true" : "false";
  throw InputError(loc(s, n) + ": " + key + ": expected a string, number or boolean");
}

// A run flag's value, checked by type; arrays of strings for arch and effects join with commas,
// three numbers for eye/target/up join as X,Y,Z.
std::string flag_value(const SweepSpec& s, const std::string& key, const toml::node& n) {
  if (kIntFlags.count(key)) {
    if (!n.is_integer()) throw InputError(loc(s, n) + ": " + key + ": expected an integer");
    return std::to_string(n.as_integer()->get());
  }
  if (kFloatFlags.count(key)) {
    if (!n.is_number()) throw InputError(loc(s, n) + ": " + key + ": expected a number");
    return n.is_integer() ? std::to_string(n.as_integer()->get()) : json(n.as_floating_point()->get()).dump();
  }
  if (auto a = n.as_array()) {
    if (key != "arch" && key != "effects" && key != "eye" && key != "target" && key != "up")
      throw InputError(loc(s, n) + ": " + key + ": expected a single value");
    std::string joined;
    for (const toml::node& e : *a) {
      const std::string v = (key == "arch" || key == "effects") ? (e.is_string() ? e.as_string()->get() : throw InputError(loc(s, e) + ": " + key + ": expected strings"))
                                                                : (e.is_number() ? scalar_text(s, e, key) : throw InputError(loc(s, e) + ": " + key + ": expected numbers"));
      joined += (joined.empty() ? "" : ",") + v;
    }
    return joined;
  }
  if (!n.is_string()) throw InputError(loc(s, n) + ": " + key + ": expected a string");
  return n.as_string()->get();
}

std::string all_flags() {
  std::string s;
  std::set<std::string> all = kStringFlags;
  all.insert(kIntFlags.begin(), kIntFlags.end());
  all.insert(kFloatFlags.begin(), kFloatFlags.end());
  for (const auto& f : all) s += (s.empty() ? "" : ", ") + f;
  return s;
}

SweepSpec load_sweep(const std::string& file) {
  SweepSpec s;
  s.file = file;
  s.base = fs::absolute(fs::path(file)).parent_path();
  std::ifstream f(file);
  if (!f) throw InputError(file + ": cannot be read");
  std::stringstream ss;
  ss << f.rdbuf();
  toml::table root;
  try {
    root = toml::parse(ss.str(), file);
  } catch (const toml::parse_error& e) {
    std::string what(e.description());
    for (char& c : what)
      if (c == '\n') c = ' ';
    throw InputError(file + ":" + std::to_string(e.source().begin.line) + ": " + what);
  }
  for (const auto& [k, v] : root)
    if (k.str() != "run" && k.str() != "grid" && k.str() != "points")
      throw InputError(loc(s, v) + ": unknown table or key '" + std::string(k.str()) + "' (a sweep file has [run] and [grid] or [[points]])");
  if (const toml::node* rn = root.get("run")) {
    const toml::table* rt = rn->as_table();
    if (!rt) throw InputError(loc(s, *rn) + ": run: expected a table");
    for (const auto& [k, v] : *rt) {
      const std::string key(k.str());
      if (key == "set" || key == "arch-set") {
        const toml::array* a = v.as_array();
        if (!a) throw InputError(loc(s, v) + ": run." + key + ": expected a list of \"KEY=VALUE\" strings");
        for (const toml::node& e : *a) {
          if (!e.is_string() || e.as_string()->get().find('=') == std::string::npos)
            throw InputError(loc(s, e) + ": run." + key + ": expected \"KEY=VALUE\" strings");
          (key == "set" ? s.sets : s.arch_sets).push_back(e.as_string()->get());
        }
      } else if (key == "reference") {
        if (!v.is_boolean()) throw InputError(loc(s, v) + ": run.reference: expected true or false");
        s.reference = v.as_boolean()->get();
      } else if (kStringFlags.count(key) || kIntFlags.count(key) || kFloatFlags.count(key)) {
        s.run.push_back({key, flag_value(s, key, v)});
      } else {
        throw InputError(loc(s, v) + ": run: unknown key '" + key + "' (run flags: " + all_flags() + ", reference, set, arch-set; "
                         "out is the sweep's --out)");
      }
    }
  }
  // A grid or list key: a run flag, "set.KEY" or "arch.KEY"; its value as the run gets it.
  auto point_value = [&](const std::string& where, const std::string& key, const toml::node& e) {
    const bool set_key = key.rfind("set.", 0) == 0 && key.size() > 4, arch_key = key.rfind("arch.", 0) == 0 && key.size() > 5;
    if (!set_key && !arch_key && !kStringFlags.count(key) && !kIntFlags.count(key) && !kFloatFlags.count(key))
      throw InputError(loc(s, e) + ": " + where + ": unknown key '" + key + "' (run flags: " + all_flags() +
                       "; \"set.KEY\" for workload and effect options; \"arch.KEY\" for architecture parameters)");
    std::string text = set_key || arch_key ? scalar_text(s, e, where + "." + key) : flag_value(s, key, e);
    if (arch_key) {  // checked like --arch-set now, not when a point runs
      try {
        parse_arch_sets({key.substr(5) + "=" + text});
      } catch (const InputError& x) {
        throw InputError(loc(s, e) + ": " + where + "." + key + ": " + x.what());
      }
    }
    return text;
  };
  const toml::node* gn = root.get("grid");
  const toml::node* ln = root.get("points");
  if (gn && ln) throw InputError(loc(s, *ln) + ": points: give [grid] (every combination) or [[points]] (a list), not both");
  if (ln) {
    const toml::array* la = ln->as_array();
    if (!la || la->empty() || !la->is_array_of_tables())
      throw InputError(loc(s, *ln) + ": points: expected [[points]] tables, one per point");
    std::set<std::string> keys;
    for (const toml::node& pn : *la) {
      std::map<std::string, std::string> point;
      for (const auto& [k, v] : *pn.as_table()) {
        if (v.is_array() && std::string(k.str()) != "arch" && std::string(k.str()) != "effects" && std::string(k.str()) != "eye" &&
            std::string(k.str()) != "target" && std::string(k.str()) != "up")
          throw InputError(loc(s, v) + ": points." + std::string(k.str()) + ": expected one value (lists go in [grid])");
        point[std::string(k.str())] = point_value("points", std::string(k.str()), v);
        keys.insert(std::string(k.str()));
      }
      if (std::find(s.list.begin(), s.list.end(), point) != s.list.end())
        throw InputError(loc(s, pn) + ": points: the same point given twice");
      s.list.push_back(std::move(point));
    }
    for (const auto& k : keys) s.grid.push_back({k, {}});
  } else {
  if (!gn) throw InputError(file + ": no [grid] table or [[points]] list (what to sweep over)");
  const toml::table* gt = gn->as_table();
  if (!gt) throw InputError(loc(s, *gn) + ": grid: expected a table");
  for (const auto& [k, v] : *gt) {
    const std::string key(k.str());
    if (!v.is_array()) point_value("grid", key, v);  // an unknown key is named before its shape
    const toml::array* a = v.as_array();
    if (!a || a->empty()) throw InputError(loc(s, v) + ": grid." + key + ": expected a non-empty list");
    std::vector<std::string> values;
    for (const toml::node& e : *a) {
      std::string text = point_value("grid", key, e);
      if (std::find(values.begin(), values.end(), text) != values.end())
        throw InputError(loc(s, e) + ": grid." + key + ": value '" + text + "' given twice");
      values.push_back(text);
    }
    s.grid.push_back({key, values});
  }
  if (s.grid.empty()) throw InputError(loc(s, *gn) + ": grid: no keys (nothing to sweep)");
  }
  try {
    if (!s.arch_sets.empty()) parse_arch_sets(s.arch_sets);
  } catch (const InputError& e) {
    throw InputError(file + ": run.arch-set: " + e.what());
  }
  return s;
}

std::string resolve_path(const SweepSpec& s, const std::string& key, const std::string& v) {
  const bool path = kPathFlags.count(key) || (key == "arch" && v.find(".toml") != std::string::npos);
  if (!path) return v;
  if (key == "media" && v == "none") return v;
  if (key == "arch") {  // a list: resolve each file entry
    std::string out, item;
    std::stringstream ss(v);
    while (std::getline(ss, item, ','))
      out += (out.empty() ? "" : ",") + (item.size() > 5 && item.substr(item.size() - 5) == ".toml" && fs::path(item).is_relative()
                                             ? (s.base / item).string() : item);
    return out;
  }
  return fs::path(v).is_relative() ? (s.base / v).string() : v;
}

std::vector<Point> make_points(const SweepSpec& s) {
  size_t n = 1;
  if (!s.list.empty()) n = s.list.size();
  else
    for (const auto& [k, v] : s.grid) n *= v.size();
  if (n > 100000) throw InputError(s.file + ": grid: " + std::to_string(n) + " points (at most 100000)");
  std::vector<Point> points;
  for (size_t i = 0; i < n; ++i) {
    Point p;
    p.index = int(i);
    // The first key varies slowest.
    size_t rest = i;
    std::vector<size_t> idx(s.grid.size());
    if (s.list.empty())
      for (size_t g = s.grid.size(); g-- > 0;) idx[g] = rest % s.grid[g].second.size(), rest /= s.grid[g].second.size();
    std::map<std::string, std::string> flags(s.run.begin(), s.run.end());
    std::vector<std::string> sets = s.sets, arch_sets = s.arch_sets;
    for (size_t g = 0; g < s.grid.size(); ++g) {
      const std::string& key = s.grid[g].first;
      if (!s.list.empty() && !s.list[i].count(key)) {  // a list point without this key: [run]'s value
        p.values.push_back("");
        continue;
      }
      const std::string& v = s.list.empty() ? s.grid[g].second[idx[g]] : s.list[i].at(key);
      p.values.push_back(v);
      if (key.rfind("set.", 0) == 0) sets.push_back(key.substr(4) + "=" + v);
      else if (key.rfind("arch.", 0) == 0) arch_sets.push_back(key.substr(5) + "=" + v);
      else flags[key] = v;
    }
    if (!flags.count("arch")) flags["arch"] = "desktop-imr";
    p.arch = resolve_path(s, "arch", flags["arch"]);
    for (const auto& [k, v] : flags) {
      if (k == "scene" && v == "default") continue;  // the embedded scene
      p.args.push_back("--" + k);
      p.args.push_back(resolve_path(s, k, v));
    }
    for (const auto& x : sets) p.args.push_back("--set"), p.args.push_back(x);
    for (const auto& x : arch_sets) p.args.push_back("--arch-set"), p.args.push_back(x);
    if (s.reference) p.args.push_back("--reference");
    points.push_back(std::move(p));
  }
  return points;
}

std::string point_dir(const std::string& out, int i) {
  char b[32];
  std::snprintf(b, sizeof b, "points/%04d", i);
  return out + "/" + b;
}

void write_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp-sweep";
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    if (!f) throw InputError(path + ": cannot be written");
  }
  fs::rename(tmp, path);
}

json point_json(const SweepSpec& s, const Point& p) {
  json params = json::object();
  for (size_t g = 0; g < s.grid.size(); ++g) params[s.grid[g].first] = p.values[g];
  return {{"point", p.index}, {"params", params}, {"args", p.args}};
}

// A point is finished when its done marker exists and it ran these parameters.
bool finished(const SweepSpec& s, const std::string& out, const Point& p) {
  const std::string d = point_dir(out, p.index);
  if (!fs::exists(d + "/done") || !fs::exists(d + "/point.json")) return false;
  try {
    std::ifstream f(d + "/point.json");
    return json::parse(f) == point_json(s, p);
  } catch (const json::exception&) {
    return false;
  }
}

std::string self_exe() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw InternalError("cannot find the tessera executable (/proc/self/exe)");
  return p.string();
}

// Starts `tessera run` for a point (stdout and stderr to its log.txt). Returns the child's pid.
pid_t start_point(const SweepSpec& s, const std::string& out, const Point& p, int threads) {
  const std::string d = point_dir(out, p.index);
  fs::remove_all(d);
  fs::create_directories(d);
  write_atomic(d + "/point.json", point_json(s, p).dump(2) + "\n");
  std::vector<std::string> args = {self_exe(), "run"};
  args.insert(args.end(), p.args.begin(), p.args.end());
  bool has_threads = false;
  for (const auto& a : p.args) has_threads |= a == "--threads";
  if (!has_threads && threads > 0) args.push_back("--threads"), args.push_back(std::to_string(threads));
  args.push_back("--out");
  args.push_back(d + "/run");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  const std::string log = d + "/log.txt";
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw InternalError("cannot start " + args[0] + " for point " + std::to_string(p.index));
  return pid;
}

std::string last_line(const std::string& path) {
  std::ifstream f(path);
  std::string line, last;
  while (std::getline(f, line))
    if (!line.empty()) last = line;
  return last;
}

// After the run exited: the done marker (written last) or the failure.
int finish_point(const std::string& out, const Point& p, int status) {
  const std::string d = point_dir(out, p.index);
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  if (code == 0) {
    write_atomic(d + "/done", "finished\n");
    return 0;
  }
  std::fprintf(stderr, "tessera: sweep: point %d failed (exit code %d): %s\n", p.index, code, last_line(d + "/log.txt").c_str());
  return code;
}

// ---- merge ----

void flatten(const json& j, const std::string& prefix, std::vector<std::pair<std::string, const json*>>& out) {
  for (const auto& [k, v] : j.items()) {
    if (k.rfind("host_", 0) == 0) continue;  // wall-clock times differ between runs of the same point
    if (prefix.empty() && (k == "name" || k == "frame_counters")) continue;
    const std::string name = prefix.empty() ? k : prefix + "." + k;
    if (v.is_object()) flatten(v, name, out);
    else if (!v.is_array()) out.push_back({name, &v});
  }
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string csv_value(const json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return csv_field(v.get<std::string>());
  return v.dump();
}

json read_stats(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InputError(path + ": missing (the point's run did not write it)");
  return json::parse(f);
}

void merge(const SweepSpec& s, const std::string& out, const std::vector<Point>& points) {
  struct Row {
    std::vector<std::string> lead;  // point, grid values, arch, pass
    std::map<std::string, std::string> values;
  };
  std::vector<Row> rows;
  std::vector<std::string> columns;
  std::set<std::string> seen;
  std::vector<std::string> run_dirs;
  for (const Point& p : points) {
    if (!finished(s, out, p)) throw InputError("sweep: point " + std::to_string(p.index) + " is not finished (" + point_dir(out, p.index) + ")");
    const std::string run = point_dir(out, p.index) + "/run";
    run_dirs.push_back(run);
    std::vector<std::pair<std::string, json>> by_arch;
    if (fs::exists(run + "/stats.json")) {
      by_arch.push_back({"", read_stats(run + "/stats.json")});
    } else {
      for (const ArchConfig& a : load_arch_list(p.arch)) {
        const std::string name = a.to_json()["name"];
        by_arch.push_back({name, read_stats(run + "/" + name + "/stats.json")});
      }
    }
    for (const auto& [dir, st] : by_arch) {
      auto add = [&](const std::string& pass, const json& j) {
        Row r;
        r.lead.push_back(std::to_string(p.index));
        for (const auto& v : p.values) r.lead.push_back(csv_field(v));
        r.lead.push_back(csv_field(st.value("arch", std::string())));
        r.lead.push_back(csv_field(pass));
        std::vector<std::pair<std::string, const json*>> flat;
        flatten(j, "", flat);
        for (const auto& [k, v] : flat) {
          if (seen.insert(k).second) columns.push_back(k);
          r.values[k] = csv_value(*v);
        }
        rows.push_back(std::move(r));
      };
      for (const json& pass : st.at("passes")) add(pass.value("name", std::string()), pass);
      add("frame", st.at("frame"));
    }
  }
  std::string csv = "point";
  for (const auto& [k, v] : s.grid) csv += "," + csv_field(k);
  csv += ",arch,pass";
  for (const auto& c : columns) csv += "," + csv_field(c);
  csv += "\n";
  for (const Row& r : rows) {
    std::string line;
    for (const auto& l : r.lead) line += (line.empty() ? "" : ",") + l;
    for (const auto& c : columns) {
      auto it = r.values.find(c);
      line += "," + (it == r.values.end() ? std::string() : it->second);
    }
    csv += line + "\n";
  }
  write_atomic(out + "/sweep.csv", csv);
  // The report: the sweep's figures, then (for small sweeps) every point's run.
  std::vector<std::string> dirs = {out};
  if (points.size() <= 16) dirs.insert(dirs.end(), run_dirs.begin(), run_dirs.end());
  write_html_report(dirs, out + "/report.html");
}

void write_sweep_json(const SweepSpec& s, const std::string& out, const std::vector<Point>& points) {
  json keys = json::array();
  for (const auto& [k, v] : s.grid) keys.push_back(k);
  json pts = json::array();
  for (const Point& p : points) pts.push_back(point_json(s, p));
  write_atomic(out + "/sweep.json", json({{"tessera_version", kVersion}, {"sweep_file", fs::absolute(s.file).string()},
                                          {"grid_keys", keys}, {"points", pts}}).dump(2) + "\n");
}

std::string sh_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs a command and returns its stdout (trimmed); throws with its output when it fails.
std::string capture(const std::string& cmd, const std::string& what) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) throw InternalError("cannot run " + what);
  std::string text;
  char buf[512];
  while (size_t n = fread(buf, 1, sizeof buf, p)) text.append(buf, n);
  const int status = pclose(p);
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  if (status != 0) {
    for (char& c : text)
      if (c == '\n') c = ' ';
    throw InputError("--slurm: " + what + " failed: " + text);
  }
  return text;
}

int submit_slurm(const SweepSpec& s, const SweepArgs& a, const std::string& out, const std::vector<Point>& todo) {
  if (std::system("command -v sbatch >/dev/null 2>&1") != 0) throw InputError("--slurm: sbatch not found on PATH (is Slurm installed?)");
  const std::string dir = out + "/slurm";
  fs::create_directories(dir);
  const std::string exe = self_exe(), file = fs::absolute(s.file).string();
  const std::string outputs = a.outputs == "default" ? "" : " --outputs " + a.outputs;
  write_atomic(dir + "/point.sh", "#!/bin/sh\n# One sweep point per array task.\nexec " + sh_quote(exe) + " sweep " + sh_quote(file) +
                                      " --out " + sh_quote(out) + outputs + " --point \"$SLURM_ARRAY_TASK_ID\"\n");
  write_atomic(dir + "/merge.sh", "#!/bin/sh\n# sweep.csv and report.html once every point finished.\nexec " + sh_quote(exe) + " sweep " +
                                      sh_quote(file) + " --out " + sh_quote(out) + outputs + " --merge\n");
  const std::string part = a.partition.empty() ? "" : " --partition=" + sh_quote(a.partition);
  std::string array_id;
  if (!todo.empty()) {
    std::string ids;
    for (const Point& p : todo) ids += (ids.empty() ? "" : ",") + std::to_string(p.index);
    array_id = capture("sbatch --parsable --job-name=tessera-sweep" + part + " --array=" + ids + " --output=" + sh_quote(dir + "/point-%a.log") +
                           " " + sh_quote(dir + "/point.sh"),
                       "sbatch of the points");
    array_id = array_id.substr(0, array_id.find(';'));
  }
  std::string merge_id = capture("sbatch --parsable --job-name=tessera-sweep-merge" + part +
                                     (array_id.empty() ? std::string() : " --dependency=afterok:" + array_id) + " --output=" +
                                     sh_quote(dir + "/merge.log") + " " + sh_quote(dir + "/merge.sh"),
                                 "sbatch of the merge");
  merge_id = merge_id.substr(0, merge_id.find(';'));
  write_atomic(dir + "/jobs.json", json({{"array_job", array_id}, {"merge_job", merge_id}, {"points", todo.size()}}).dump() + "\n");
  if (array_id.empty())
    std::printf("tessera: every point is finished; submitted the merge as Slurm job %s (sweep.csv, report.html in %s)\n", merge_id.c_str(), out.c_str());
  else
    std::printf("tessera: submitted %zu point(s) as Slurm array job %s and the merge as job %s (afterok); sweep.csv and "
                "report.html appear in %s when it ends\n", todo.size(), array_id.c_str(), merge_id.c_str(), out.c_str());
  return 0;
}

int run_local(const SweepSpec& s, const SweepArgs& a, const std::string& out, const std::vector<Point>& points, const std::vector<Point>& todo) {
  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  const int jobs = a.jobs > 0 ? a.jobs : cores;
  const int threads = std::max(1, cores / jobs);
  std::printf("tessera: sweep of %zu point(s): %zu to run, %zu already finished; %d at once\n", points.size(), todo.size(),
              points.size() - todo.size(), jobs);
  std::fflush(stdout);
  const bool tty = isatty(2) != 0;
  const auto start = std::chrono::steady_clock::now();
  std::map<pid_t, const Point*> running;
  size_t next = 0, done = 0;
  int worst = 0;
  while (next < todo.size() || !running.empty()) {
    while (next < todo.size() && int(running.size()) < jobs && worst == 0) {
      const Point& p = todo[next++];
      running[start_point(s, out, p, threads)] = &p;
    }
    if (worst != 0 && running.empty()) break;
    int status = 0;
    const pid_t pid = waitpid(-1, &status, 0);
    if (pid < 0) break;
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const int code = finish_point(out, *it->second, status);
    if (code != 0 && worst == 0) worst = code;
    running.erase(it);
    ++done;
    if (tty) {
      const double s_el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double eta = done ? s_el / double(done) * double(todo.size() - done) : 0.0;
      std::fprintf(stderr, "\r[%.0fs] sweep: %zu/%zu points done, %zu running, ETA %.0fs      ", s_el, done, todo.size(), running.size(), eta);
    }
  }
  if (tty && done) std::fprintf(stderr, "\n");
  if (worst != 0) {
    std::fprintf(stderr, "tessera: sweep: stopped after a failed point; finished points are kept (run again to resume)\n");
    return worst == 2 ? 2 : 3;
  }
  merge(s, out, points);
  std::printf("tessera: sweep finished: %s/sweep.csv, %s/report.html\n", out.c_str(), out.c_str());
  return 0;
}

}  // namespace

int cmd_sweep(const SweepArgs& a) {
  if (a.outputs != "minimal" && a.outputs != "default")
    throw InputError("--outputs: expected minimal or default, got '" + a.outputs + "'");
  const SweepSpec s = load_sweep(a.file);
  std::vector<Point> points = make_points(s);
  // Only minimal changes a point's arguments, so sweeps without --outputs resume as before; a point run
  // with the other set of outputs is not finished for this one.
  if (a.outputs == "minimal")
    for (Point& p : points) p.args.insert(p.args.end(), {"--outputs", "minimal"});
  // Every point's architectures are checked before anything runs (names, files, --arch-set values).
  {
    std::set<std::string> checked;
    for (const Point& p : points) {
      std::vector<std::string> sets;
      for (size_t i = 0; i + 1 < p.args.size(); ++i)
        if (p.args[i] == "--arch-set") sets.push_back(p.args[i + 1]);
      std::string key = p.arch;
      for (const auto& x : sets) key += "|" + x;
      if (!checked.insert(key).second) continue;
      try {
        std::vector<ArchConfig> archs = load_arch_list(p.arch);
        const std::vector<ArchSet> parsed = parse_arch_sets(sets);
        for (ArchConfig& c : archs) apply_arch_sets(c, parsed);
      } catch (const InputError& e) {
        throw InputError(a.file + ": point " + std::to_string(p.index) + ": " + e.what());
      }
    }
  }
  const std::string out = fs::absolute(a.out).lexically_normal().string();
  if (a.point >= 0) {
    if (a.point >= int(points.size()))
      throw InputError("--point: " + std::to_string(a.point) + " is not a point of " + a.file + " (0.." + std::to_string(points.size() - 1) + ")");
    const Point& p = points[size_t(a.point)];
    if (finished(s, out, p)) return 0;
    int status = 0;
    const pid_t pid = start_point(s, out, p, 0);
    if (waitpid(pid, &status, 0) < 0) throw InternalError("waitpid failed for point " + std::to_string(p.index));
    const int code = finish_point(out, p, status);
    return code == 0 ? 0 : (code == 2 ? 2 : 3);
  }
  if (a.merge) {
    merge(s, out, points);
    std::printf("tessera: sweep merged: %s/sweep.csv, %s/report.html\n", out.c_str(), out.c_str());
    return 0;
  }
  fs::create_directories(out + "/points");
  write_sweep_json(s, out, points);
  // A changed sweep file invalidates the old merge.
  fs::remove(out + "/sweep.csv");
  fs::remove(out + "/report.html");
  std::vector<Point> todo;
  for (const Point& p : points)
    if (!finished(s, out, p)) todo.push_back(p);
  return a.slurm ? submit_slurm(s, a, out, todo) : run_local(s, a, out, points, todo);
}

}  // namespace tessera
