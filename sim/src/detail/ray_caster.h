// osteon::sim (private): first-hit ray casting against a few triangle meshes, Embree behind a
// PImpl so that no Embree header reaches any other file.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "osteon/core/mesh.h"

namespace osteon::sim::detail {

/// The first surface a ray meets: which mesh (index into the constructor's list) and which
/// triangle (row of that mesh's F); -1 for a miss.
struct RayHit {
  std::int32_t geometry = -1;
  std::int32_t triangle = -1;
};

/// Immutable after construction; first_hit is thread-safe.
///
/// The vertices are rounded to float for Embree, so callers must recompute hit points in double
/// from the returned triangle. Scenes are built with RTC_SCENE_FLAG_ROBUST (watertight
/// traversal: a ray cannot slip between two triangles sharing an edge and reach a hidden
/// surface) and the default build quality, whose BVH is the same for any thread count (Embree
/// made the default builders deterministic in 2.5.0, RenderKit/embree#20), so ties between
/// triangles at equal distance are broken the same way on every run.
class RayCaster {
 public:
  /// meshes[i] becomes geometry i; the pointers are only read during construction.
  /// Throws DependencyError with Embree's message if the device or scene cannot be built.
  explicit RayCaster(const std::vector<const TriMesh*>& meshes);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// First hit of the ray origin + t * direction, t in [0, inf) (direction need not be unit).
  /// The ray is given in float because that is the ray Embree traces: callers use the same
  /// float values, widened to double, as the beam they report.
  RayHit first_hit(const float origin[3], const float direction[3]) const;

  /// Throws DependencyError if Embree reported an error since construction (the error callback
  /// may fire inside first_hit, where throwing through Embree is not allowed).
  void check_errors() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace osteon::sim::detail
