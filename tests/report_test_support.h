// Helpers of the report, timeline and sweep tests: run the tessera binary, read files.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/test_support.h"

namespace tessera::test {

struct CliResult {
  int code = -1;
  std::string out, err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

inline std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// A fresh, empty folder for the current test.
inline std::string fresh_dir(const std::string& group) {
  const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const std::string d = tmp_dir(group + "/" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// Runs a shell command with stdout/stderr captured in files under `dir`.
inline CliResult run_shell(const std::string& dir, const std::string& command) {
  static int n = 0;
  const std::string tag = dir + "/.io" + std::to_string(n++);
  std::string cmd = command;
  cmd += " >" + shell_quote(tag + ".out") + " 2>" + shell_quote(tag + ".err") + " </dev/null";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(tag + ".out");
  r.err = slurp(tag + ".err");
  std::filesystem::remove(tag + ".out");
  std::filesystem::remove(tag + ".err");
  return r;
}

inline CliResult tessera_run(const std::string& dir, const std::vector<std::string>& args) {
  std::string cmd = shell_quote(TESSERA_BINARY);
  for (const auto& a : args) {
    cmd += ' ';
    cmd += shell_quote(a);
  }
  return run_shell(dir, cmd);
}

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << path;
  return nlohmann::json::parse(f);
}

}  // namespace tessera::test
