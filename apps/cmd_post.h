// `tessera post IN.exr [--effects ...] [--arch ...] --out DIR`.
#pragma once
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace tessera {

struct PostArgs {
  CLI::App* cmd = nullptr;
  std::string input, effects, arch = "desktop-imr", out;
  std::vector<std::string> set;
  int frames = 1, threads = 0;
  double fps = 30.0;
  float fovy = 60.0f;
};

void add_post_command(CLI::App& app, PostArgs& args);
int cmd_post(const PostArgs& args);

}  // namespace tessera
