// The only file of osteon_sim that includes Embree.
#include "detail/ray_caster.h"

#include <embree3/rtcore.h>

#include <limits>
#include <string>

#include "osteon/core/error.h"
#include "osteon/embree_device/device.h"

namespace osteon::sim::detail {

struct RayCaster::Impl {
  // Declaration order matters: the scene must be released before its device.
  embree_device::Device device{"sim::RayCaster"};
  embree_device::Scene scene{device};

  void throw_if_failed(const char* step) const { device.throw_if_failed(step); }
};

RayCaster::RayCaster(const std::vector<const TriMesh*>& meshes) : impl_(std::make_unique<Impl>()) {
  rtcSetSceneFlags(impl_->scene.get(), RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene.get(), RTC_BUILD_QUALITY_MEDIUM);

  for (std::size_t i = 0; i < meshes.size(); ++i) {
    const TriMesh& mesh = *meshes[i];
    RTCGeometry geometry = rtcNewGeometry(impl_->device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
    impl_->throw_if_failed("creating a triangle geometry");
    // rtcSetNewGeometryBuffer pads the buffer as Embree's SIMD loads require.
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                                 RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                                 static_cast<std::size_t>(mesh.V.rows())));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0,
                                                                   RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                                   static_cast<std::size_t>(mesh.F.rows())));
    if (!vertices || !indices) {
      rtcReleaseGeometry(geometry);
      impl_->throw_if_failed("allocating geometry buffers");
      throw DependencyError("sim::RayCaster: Embree returned no geometry buffer");
    }
    for (Eigen::Index v = 0; v < mesh.V.rows(); ++v) {
      for (int k = 0; k < 3; ++k) vertices[3 * v + k] = static_cast<float>(mesh.V(v, k));
    }
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      for (int k = 0; k < 3; ++k) indices[3 * f + k] = static_cast<unsigned>(mesh.F(f, k));
    }
    rtcCommitGeometry(geometry);
    const unsigned id = rtcAttachGeometry(impl_->scene.get(), geometry);
    rtcReleaseGeometry(geometry);  // the scene holds its own reference
    impl_->throw_if_failed("attaching a geometry");
    if (id != i) throw DependencyError("sim::RayCaster: Embree assigned an unexpected geometry id");
  }
  rtcCommitScene(impl_->scene.get());
  impl_->throw_if_failed("building the scene");
}

RayCaster::~RayCaster() = default;

RayHit RayCaster::first_hit(const float origin[3], const float direction[3]) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit query;
  query.ray.org_x = origin[0];
  query.ray.org_y = origin[1];
  query.ray.org_z = origin[2];
  query.ray.dir_x = direction[0];
  query.ray.dir_y = direction[1];
  query.ray.dir_z = direction[2];
  query.ray.tnear = 0.0f;
  query.ray.tfar = std::numeric_limits<float>::infinity();
  query.ray.time = 0.0f;
  // Debian's Embree is built with ray masks: a mask of 0 would hit nothing.
  query.ray.mask = 0xFFFFFFFFu;
  query.ray.id = 0;
  query.ray.flags = 0;
  query.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  query.hit.primID = RTC_INVALID_GEOMETRY_ID;
  query.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene.get(), &context, &query);
  RayHit hit;
  if (query.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
    hit.geometry = static_cast<std::int32_t>(query.hit.geomID);
    hit.triangle = static_cast<std::int32_t>(query.hit.primID);
  }
  return hit;
}

void RayCaster::check_errors() const {
  impl_->throw_if_failed("casting rays");
}

}  // namespace osteon::sim::detail
