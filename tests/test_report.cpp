// `tessera report`: the HTML file is self-contained (no URL, images as data: PNGs that decode to the run's
// own files), holds the run's figures, rejects bad input with exit code 2, and renders in headless
// Chromium without errors, outside requests or a blank page.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "analysis/image_io.h"
#include "tests/report_test_support.h"

using namespace tessera;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// One small four-architecture run shared by the tests of this file (made once per process).
const std::string& shared_run() {
  static std::string dir;
  if (!dir.empty()) return dir;
  dir = test::tmp_dir("report/shared_run_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  auto r = test::tessera_run(test::tmp_dir("report"), {"run", "--camera", "0", "--width", "128", "--height", "72", "--effects", "ssao",
                                                       "--arch", "desktop-imr,mali-g710-like,adreno-740-like,apple-like", "--out", dir});
  EXPECT_EQ(r.code, 0) << r.err;
  return dir;
}

std::string b64decode(const std::string& in) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::string out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : in) {
    const int v = val(c);
    if (v < 0) continue;
    acc = (acc << 6) | uint32_t(v), bits += 6;
    if (bits >= 8) bits -= 8, out += char((acc >> bits) & 0xff);
  }
  return out;
}

TEST(Report, SelfContainedWithTheRunsFigures) {
  const std::string run = shared_run();
  const std::string out = test::fresh_dir("report");
  auto r = test::tessera_run(out, {"report", run, "--out", out + "/r.html"});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string html = test::slurp(out + "/r.html");
  ASSERT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  // No URL of any kind: nothing to fetch when opened (base64 has no ':').
  EXPECT_EQ(html.find("://"), std::string::npos);
  EXPECT_EQ(html.find("url("), std::string::npos);
  // Every src is a data: PNG; the first is frame.png byte for byte.
  std::vector<std::string> srcs;  // (std::regex recurses per character: too deep for base64 images)
  for (size_t p = html.find("src=\""); p != std::string::npos; p = html.find("src=\"", p + 1)) {
    const size_t end = html.find('"', p + 5);
    ASSERT_NE(end, std::string::npos);
    srcs.push_back(html.substr(p + 5, end - p - 5));
  }
  ASSERT_GE(srcs.size(), 3u) << "frame, overdraw and the AO target";
  for (const auto& s : srcs) EXPECT_EQ(s.rfind("data:image/png;base64,", 0), 0u) << s.substr(0, 40);
  EXPECT_EQ(b64decode(srcs[0].substr(22)), test::slurp(run + "/frame.png"));
  EXPECT_EQ(b64decode(srcs[1].substr(22)), test::slurp(run + "/overdraw.png"));
  // Each architecture's frame time and every pass name appear; the IMR comes first.
  size_t imr = html.find("<td>desktop-imr</td>"), mali = html.find("<td>mali-g710-like</td>");
  EXPECT_NE(imr, std::string::npos);
  EXPECT_LT(imr, mali);
  for (const std::string arch : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"}) {
    const json st = test::read_json(run + "/" + arch + "/stats.json");
    char ms[32];
    std::snprintf(ms, sizeof ms, "%.3f", st["frame"]["time_ms"].get<double>());
    EXPECT_NE(html.find("<td>" + arch + "</td><td>"), std::string::npos) << arch;
    EXPECT_NE(html.find(ms), std::string::npos) << arch << " frame time " << ms;
    for (const json& p : st["passes"]) EXPECT_NE(html.find("<td>" + p["name"].get<std::string>() + "</td>"), std::string::npos);
    EXPECT_NE(html.find("DRAM bytes per pass by category on " + arch), std::string::npos);
  }
  // Tile heat maps: one rect per tile of the mali primitives map (tiles.json), titled with its count.
  const json tiles = test::read_json(run + "/mali-g710-like/tiles.json");
  const json* best = nullptr;
  uint64_t most = 0;
  for (const json& p : tiles["passes"])
    if (p.contains("primitives_per_tile")) {
      uint64_t s = 0;
      for (const json& v : p["primitives_per_tile"]["values"]) s += v.get<uint64_t>();
      if (!best || s > most) best = &p, most = s;
    }
  ASSERT_NE(best, nullptr);
  const auto& v = (*best)["primitives_per_tile"]["values"];
  const size_t tx = (*best)["primitives_per_tile"]["tiles_x"];
  for (size_t i = 0; i < v.size(); i += 7) {
    const std::string t = "<title>tile " + std::to_string(i % tx) + "," + std::to_string(i / tx) + ": " + std::to_string(v[i].get<uint64_t>());
    EXPECT_NE(html.find(t), std::string::npos) << t;
  }
  EXPECT_NE(html.find("primitives per tile, pass " + (*best)["name"].get<std::string>()), std::string::npos);
}

TEST(Report, BadInputIsOneLineAndExit2) {
  const std::string out = test::fresh_dir("report");
  fs::create_directories(out + "/empty");
  fs::create_directories(out + "/broken");
  { std::ofstream(out + "/broken/stats.json") << "{ not json"; }
  for (const auto& [dir, what] : std::vector<std::pair<std::string, std::string>>{
           {out + "/missing", "no such folder"}, {out + "/empty", "not a run folder"}, {out + "/broken", "malformed JSON"}}) {
    auto r = test::tessera_run(out, {"report", dir, "--out", out + "/r.html"});
    EXPECT_EQ(r.code, 2) << dir;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(dir), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out + "/r.html"));
  }
  auto r = test::tessera_run(out, {"report", shared_run(), "--out", out + "/no/such/dir/r.html"});
  EXPECT_EQ(r.code, 2) << r.err;
}

std::string find_chromium() {
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (fs::exists(p)) return p;
  return "";
}

// Chromium's own flags for a run that makes no network traffic (the resolver maps every host to nothing).
std::string chromium_cmd(const std::string& chromium, const std::string& dir, const std::string& extra) {
  const std::string profile = dir + "/profile";
  fs::remove_all(profile);
  fs::create_directories(profile);
  return test::shell_quote(chromium) +
         " --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update --no-first-run"
         " --disable-sync --host-resolver-rules='MAP * ~NOTFOUND' --disable-extensions"
         " --disable-features=NetworkTimeServiceQuerying --enable-logging=stderr --v=0"
         " --log-net-log=" + test::shell_quote(dir + "/net.json") + " --user-data-dir=" + test::shell_quote(profile) + " " + extra;
}

// The net log is JSON; Chromium may end it without closing the events list when it exits quickly.
json read_net_log(const std::string& path) {
  std::string t = test::slurp(path);
  try {
    return json::parse(t);
  } catch (const json::exception&) {
    while (!t.empty() && (t.back() == '\n' || t.back() == ',' || t.back() == ' ')) t.pop_back();
    return json::parse(t + "]}");
  }
}

TEST(Report, RendersInHeadlessChromium) {
  const std::string chromium = find_chromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium not installed (bash scripts/setup.sh --test installs it), skipped";
  const std::string out = test::fresh_dir("report");
  auto r = test::tessera_run(out, {"report", shared_run(), "--out", out + "/r.html"});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string url = "file://" + fs::absolute(out + "/r.html").string();
  // 1. The DOM after load: the report's script sets the title when every image decoded and no script failed.
  auto dom = test::run_shell(out, "timeout 90 " + chromium_cmd(chromium, out, "--dump-dom " + test::shell_quote(url)));
  ASSERT_EQ(dom.code, 0) << dom.err.substr(0, 2000);
  const size_t t0 = dom.out.find("<title>"), t1 = dom.out.find("</title>");
  ASSERT_TRUE(t0 != std::string::npos && t1 != std::string::npos) << dom.out.substr(0, 500);
  const std::string title = dom.out.substr(t0 + 7, t1 - t0 - 7);
  EXPECT_EQ(title.rfind("tessera report: ok", 0), 0u) << title;
  // No console errors (Chromium logs console messages as CONSOLE lines).
  std::istringstream lines(dom.err);
  for (std::string line; std::getline(lines, line);)
    if (line.find("CONSOLE") != std::string::npos) ADD_FAILURE() << "console: " << line;
  // 2. The net log: the page requested nothing; nothing left the machine. Chromium's own background
  // requests (component updater, account check) are browser-initiated and end at the resolver's ~NOTFOUND.
  const json net = read_net_log(out + "/net.json");
  std::map<int, std::string> types;
  for (const auto& [name, id] : net["constants"]["logEventTypes"].items()) types[id.get<int>()] = name;
  for (const json& e : net["events"]) {
    const std::string type = types[e["type"].get<int>()];
    const json p = e.value("params", json::object());
    if (type == "URL_REQUEST_START_JOB" && p.contains("url")) {
      const std::string u = p.value("url", std::string());
      if (u == url) continue;
      EXPECT_EQ(p.value("initiator", std::string()), "not an origin") << "the page requested " << u;
      std::printf("  chromium's own request (resolved to nothing): %s\n", u.substr(0, 60).c_str());
    }
    EXPECT_NE(type, "TCP_CONNECT_ATTEMPT") << p.dump();
    EXPECT_NE(type, "SOCKET_BYTES_SENT") << p.dump();
    EXPECT_NE(type, "UDP_BYTES_SENT") << p.dump();
    if (type == "HOST_RESOLVER_MANAGER_REQUEST" || type == "HOST_RESOLVER_DNS_TASK") {
      EXPECT_FALSE(p.contains("address_list")) << p.dump();
    }
  }
  // 3. A screenshot that is not blank: luminance varies.
  auto shot = test::run_shell(out, "timeout 90 " + chromium_cmd(chromium, out, "--window-size=1280,1600 --screenshot=" +
                                                                              test::shell_quote(out + "/shot.png") + " " + test::shell_quote(url)));
  ASSERT_EQ(shot.code, 0) << shot.err.substr(0, 2000);
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> px = read_png(out + "/shot.png", w, h);
  ASSERT_EQ(w, 1280u);
  double sum = 0, sum2 = 0;
  std::set<uint32_t> colours;
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    const double y = 0.2126 * px[4 * i] + 0.7152 * px[4 * i + 1] + 0.0722 * px[4 * i + 2];
    sum += y, sum2 += y * y;
    if (colours.size() < 1000) colours.insert(px[4 * i] | px[4 * i + 1] << 8 | px[4 * i + 2] << 16);
  }
  const double n = double(w) * h, mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_GT(var, 100.0) << "blank screenshot (luminance variance " << var << ")";
  EXPECT_GT(colours.size(), 50u);
}

}  // namespace

namespace {
// .ci/run calls exactly the README's test command (the second fenced command, a line of its own), which installs the
// test-only packages (setup.sh --test) this file's browser test and the Slurm test use.
TEST(Setup, CiRunsTheReadmeTestCommand) {
  const std::string readme = test::slurp(std::string(TESSERA_SOURCE_DIR) + "/README.md");
  std::vector<std::string> blocks;
  for (size_t p = readme.find("```\n"); p != std::string::npos;) {
    const size_t e = readme.find("\n```", p + 4);
    if (e == std::string::npos) break;
    blocks.push_back(readme.substr(p + 4, e - p - 4));
    p = readme.find("```\n", e + 4);
  }
  ASSERT_GE(blocks.size(), 2u);
  EXPECT_EQ(blocks[1], "bash scripts/setup.sh --test && ctest --test-dir build --output-on-failure -j2");
  const std::string ci = test::slurp(std::string(TESSERA_SOURCE_DIR) + "/.ci/run");
  // One of its lines is exactly that command (other CI legs may follow it).
  bool found = false;
  std::istringstream in(ci);
  for (std::string line; std::getline(in, line);) found |= line == blocks[1];
  EXPECT_TRUE(found) << ".ci/run does not call `" << blocks[1] << "`:\n" << ci;
}
}  // namespace
