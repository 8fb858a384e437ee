// Effect "hiz": the hierarchical depth pyramid of `depth` (ss_lighting.h: add_hiz_pass), published as
// `hiz` for any effect that wants it. One compute pass, a dispatch per level: level 0 copies the depth
// buffer (sample 0 of a multisampled one), each further level reduces 2x2 texels of the one below plus
// the extra row and column of odd sizes, keeping the nearest (r: min, max under reversed-Z) and the
// farthest (g) window depth. Nothing reads it unless ssr or ssgi trace with it: the graph then culls it.
// ssr (tracer=hiz) and ssgi build the same pass themselves when --effects does not list hiz.
#include "ss_lighting.h"

namespace tessera {

namespace {

class Hiz final : public Effect {
 public:
  std::string name() const override { return "hiz"; }
  std::string description() const override {
    return "hierarchical min/max depth pyramid (RG32F mip chain) of depth, published as hiz for screen-space tracing";
  }
  Stage stage() const override { return Stage::Geometry; }
  std::vector<std::string> reads() const override { return {"depth"}; }
  std::vector<std::string> writes() const override { return {"hiz"}; }
  void build(FrameBuild& f) override { add_hiz_pass(f); }
};

const bool registered = (register_effect("hiz", [] { return std::make_unique<Hiz>(); }), true);

}  // namespace

}  // namespace tessera
