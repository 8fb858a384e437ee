// Adobe/Resolve `.cube` 3D LUT files (Adobe "Cube LUT Specification 1.0"): TITLE, LUT_3D_SIZE N
// (2..256), DOMAIN_MIN/DOMAIN_MAX r g b, then N^3 lines of "r g b" with red changing fastest, then
// green, then blue; '#' comments and blank lines anywhere. 1D LUTs are refused.
#pragma once
#include <glm/glm.hpp>
#include <string>
#include <vector>

namespace tessera {

struct CubeLut {
  std::string title;
  uint32_t size = 0;
  glm::vec3 domain_min{0.0f}, domain_max{1.0f};
  std::vector<glm::vec3> table;  // size^3 entries, index r + size (g + size b)
};

// Throws InputError "FILE:LINE: problem" for anything malformed (or "FILE: ..." when it cannot be read).
CubeLut read_cube_lut(const std::string& path);
CubeLut parse_cube_lut(const std::string& text, const std::string& name);

}  // namespace tessera
