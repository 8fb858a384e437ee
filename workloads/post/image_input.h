// The frame of `tessera post`: a linear EXR (from another renderer or an earlier run) as the frame's
// `hdr`, and its `Z` channel (view distance, as renderers write it) as the frame's `depth` when present,
// so the post chain runs and is costed on a user's image like on a rendered frame.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "workloads/frame/feature.h"
#include "workloads/workload.h"

namespace tessera {

struct PostImage {
  std::string path;
  uint32_t width = 0, height = 0;
  std::vector<glm::vec4> rgba;  // row 0 at the top; A = 1 when the file has none
  std::vector<float> z;         // view distance per pixel; empty without a Z channel
};
// Needs R, G and B channels (A and Z optional); InputError naming the file otherwise.
PostImage read_post_image(const std::string& path);

// The camera `tessera post` assumes: at the origin looking down -Z with the given vertical field of view,
// near 0.1 m, far beyond the farthest finite Z.
FrameInput post_frame_input(const PostImage& img, float fovy_deg);

class ImageInputWorkload final : public Workload {
 public:
  explicit ImageInputWorkload(PostImage img) : img_(std::move(img)) {}
  std::string name() const override { return "post"; }
  std::string description() const override { return "an existing linear EXR as the frame's hdr (tessera post)"; }
  void prepare(Device& dev, const Scene& scene) override;
  std::vector<FrameNode> frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) override;
  std::string why_missing(const std::string& name) const override;
  // The image of the next frames (same size and channels), e.g. a scene that gets brighter.
  void replace_image(PostImage img) { img_ = std::move(img); }

 private:
  PostImage img_;
  ResourceId hdr_ = kNoResource, depth_ = kNoResource;
};

}  // namespace tessera
