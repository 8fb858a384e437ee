// Tessera's OpenVDB reader, a module that workloads/volume/media.cpp loads with dlopen on the first .vdb
// medium: linking libopenvdb into the executables costs every process about 0.07 s of dynamic linking.
// The interface is one C function; errors come back as the one-line message media.cpp throws.
#include <openvdb/openvdb.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "media.h"

namespace tessera {
namespace {

struct VdbError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

void load(const std::string& path, const std::string& grid_name, DenseGrid& dst) {
  static const bool init = (openvdb::initialize(), true);
  (void)init;
  if (!std::filesystem::exists(path)) throw VdbError(path + ": no such OpenVDB file");
  openvdb::GridBase::Ptr base;
  try {
    openvdb::io::File file(path);
    file.open(false);
    if (!file.hasGrid(grid_name)) {
      std::string names;
      for (auto it = file.beginName(); it != file.endName(); ++it) names += (names.empty() ? "" : ", ") + it.gridName();
      file.close();
      throw VdbError(path + ": no grid '" + grid_name + "' (grids: " + (names.empty() ? "none" : names) + ")");
    }
    base = file.readGrid(grid_name);
    file.close();
  } catch (const openvdb::Exception& e) {
    throw VdbError(path + ": not a readable OpenVDB file (" + std::string(e.what()) + ")");
  }
  openvdb::FloatGrid::Ptr g = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  if (!g) throw VdbError(path + ": grid '" + grid_name + "' is not a float grid (" + base->valueType() + ")");
  const openvdb::math::Transform& xf = g->transform();
  // Axis-aligned index-to-world maps only: the grid becomes a 3D texture over a world box.
  const openvdb::Vec3d o = xf.indexToWorld(openvdb::Vec3d(0, 0, 0));
  const openvdb::Vec3d ex = xf.indexToWorld(openvdb::Vec3d(1, 0, 0)) - o, ey = xf.indexToWorld(openvdb::Vec3d(0, 1, 0)) - o,
                       ez = xf.indexToWorld(openvdb::Vec3d(0, 0, 1)) - o;
  auto off_axis = [](const openvdb::Vec3d& v, int axis) {
    double m = 0.0;
    for (int i = 0; i < 3; ++i)
      if (i != axis) m = std::max(m, std::abs(v[i]));
    return m > 1e-9 * std::abs(v[axis]) || !(v[axis] > 0.0);
  };
  if (!xf.isLinear() || off_axis(ex, 0) || off_axis(ey, 1) || off_axis(ez, 2))
    throw VdbError(path + ": grid '" + grid_name + "' has a rotated, mirrored or non-linear transform (axis-aligned only)");
  const openvdb::CoordBBox bb = g->evalActiveVoxelBoundingBox();
  DenseGrid* out = &dst;
  out->source = path + ":" + grid_name;
  if (bb.empty()) return;  // no active voxels: an empty medium
  const openvdb::Coord dim = bb.dim();
  constexpr int kMaxDim = 512;
  if (dim.x() > kMaxDim || dim.y() > kMaxDim || dim.z() > kMaxDim)
    throw VdbError(path + ": grid '" + grid_name + "' spans more than " + std::to_string(kMaxDim) + " voxels along an axis");
  out->dims = glm::uvec3(uint32_t(dim.x()), uint32_t(dim.y()), uint32_t(dim.z()));
  const openvdb::Vec3d lo = xf.indexToWorld(bb.min().asVec3d() - openvdb::Vec3d(0.5));
  const openvdb::Vec3d hi = xf.indexToWorld(bb.max().asVec3d() + openvdb::Vec3d(0.5));
  out->world_min = glm::vec3(float(lo.x()), float(lo.y()), float(lo.z()));
  out->world_max = glm::vec3(float(hi.x()), float(hi.y()), float(hi.z()));
  out->values.resize(size_t(dim.x()) * dim.y() * dim.z());
  auto acc = g->getConstAccessor();
  for (int z = 0; z < dim.z(); ++z)
    for (int y = 0; y < dim.y(); ++y)
      for (int x = 0; x < dim.x(); ++x) {
        const float v = acc.getValue(bb.min() + openvdb::Coord(x, y, z));
        if (!std::isfinite(v) || v < 0.0f)
          throw VdbError(path + ": grid '" + grid_name + "' holds a negative or non-finite density (" + std::to_string(v) + ")");
        out->values[(size_t(z) * dim.y() + y) * dim.x() + x] = v;
      }
}

}  // namespace
}  // namespace tessera

// 0 and `out` filled, or 1 and `error` set.
extern "C" int tessera_vdb_load_grid(const char* path, const char* grid, tessera::DenseGrid* out, std::string* error) {
  try {
    tessera::load(path, grid, *out);
    return 0;
  } catch (const std::exception& e) {
    *error = e.what();
    return 1;
  }
}
