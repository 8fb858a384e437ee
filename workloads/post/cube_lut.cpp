#include "cube_lut.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "sim/common.h"

namespace tessera {

CubeLut parse_cube_lut(const std::string& text, const std::string& name) {
  CubeLut lut;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  bool have_min = false, have_max = false;
  auto fail = [&](const std::string& what) { throw InputError(name + ":" + std::to_string(number) + ": " + what); };
  auto floats = [&](std::istringstream& s, int n, const std::string& what) {
    glm::vec3 v(0.0f);
    for (int i = 0; i < n; ++i) {
      std::string tok;
      if (!(s >> tok)) fail(what + ": expected " + std::to_string(n) + " numbers");
      char* end = nullptr;
      v[i] = std::strtof(tok.c_str(), &end);
      if (*end || !std::isfinite(v[i])) fail(what + ": '" + tok + "' is not a finite number");
    }
    std::string extra;
    if (s >> extra) fail(what + ": unexpected '" + extra + "' after " + std::to_string(n) + " numbers");
    return v;
  };
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream s(line);
    std::string key;
    if (!(s >> key)) continue;
    if (key == "TITLE") {
      const size_t q0 = line.find('"'), q1 = line.rfind('"');
      lut.title = q0 != std::string::npos && q1 > q0 ? line.substr(q0 + 1, q1 - q0 - 1) : "";
    } else if (key == "LUT_3D_SIZE") {
      if (lut.size) fail("LUT_3D_SIZE given twice");
      if (!lut.table.empty()) fail("LUT_3D_SIZE after table data");
      long n = 0;
      std::string extra;
      if (!(s >> n) || (s >> extra) || n < 2 || n > 256) fail("LUT_3D_SIZE must be an integer 2..256");
      lut.size = uint32_t(n);
      lut.table.reserve(size_t(n) * n * n);
    } else if (key == "LUT_1D_SIZE") {
      fail("1D LUTs are not supported (grade.lut needs a LUT_3D_SIZE file)");
    } else if (key == "DOMAIN_MIN") {
      lut.domain_min = floats(s, 3, "DOMAIN_MIN");
      have_min = true;
    } else if (key == "DOMAIN_MAX") {
      lut.domain_max = floats(s, 3, "DOMAIN_MAX");
      have_max = true;
    } else if (std::isdigit(static_cast<unsigned char>(key[0])) || key[0] == '-' || key[0] == '+' || key[0] == '.') {
      if (!lut.size) fail("table data before LUT_3D_SIZE");
      if (lut.table.size() == size_t(lut.size) * lut.size * lut.size) fail("more than LUT_3D_SIZE^3 table lines");
      std::istringstream row(line);
      lut.table.push_back(floats(row, 3, "table line"));
    } else {
      fail("unknown keyword '" + key + "'");
    }
  }
  (void)have_min;
  (void)have_max;
  if (!lut.size) throw InputError(name + ": no LUT_3D_SIZE line");
  const size_t want = size_t(lut.size) * lut.size * lut.size;
  if (lut.table.size() != want)
    throw InputError(name + ":" + std::to_string(number) + ": " + std::to_string(lut.table.size()) + " table lines, LUT_3D_SIZE " +
                     std::to_string(lut.size) + " needs " + std::to_string(want));
  for (int i = 0; i < 3; ++i)
    if (!(lut.domain_max[i] > lut.domain_min[i])) throw InputError(name + ": DOMAIN_MAX must exceed DOMAIN_MIN in every channel");
  return lut;
}

CubeLut read_cube_lut(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path + ": cannot open the .cube file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_cube_lut(ss.str(), path);
}

}  // namespace tessera
