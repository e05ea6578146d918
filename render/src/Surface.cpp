#include <voxlens/render/Surface.h>

#include <voxlens/sparse/Error.h>

#include <embree3/rtcore.h>

#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <limits>

namespace voxlens {

using openvdb::Vec3d;

struct SurfaceRenderer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  const Mesh& mesh;
  explicit Impl(const Mesh& m) : mesh(m) {}
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  /// The nearest hit of a world ray: distance, and the interpolated vertex normal.
  bool intersect(const Ray& ray, float& distance, Vec3d& normal) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit hit{};
    hit.ray.org_x = float(ray.origin.x());
    hit.ray.org_y = float(ray.origin.y());
    hit.ray.org_z = float(ray.origin.z());
    hit.ray.dir_x = float(ray.direction.x());
    hit.ray.dir_y = float(ray.direction.y());
    hit.ray.dir_z = float(ray.direction.z());
    hit.ray.tnear = 0.0f;
    hit.ray.tfar = std::numeric_limits<float>::infinity();
    hit.ray.mask = 0xFFFFFFFFu;
    hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &hit);
    if (hit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    distance = hit.ray.tfar;
    const openvdb::Vec3I& t = mesh.triangles[hit.hit.primID];
    const float u = hit.hit.u, v = hit.hit.v;
    normal = (Vec3d(mesh.normals[t[0]]) * (1.0 - u - v) + Vec3d(mesh.normals[t[1]]) * u + Vec3d(mesh.normals[t[2]]) * v)
                 .unitSafe();
    return true;
  }
};

SurfaceRenderer::SurfaceRenderer(const Mesh& mesh) : impl_(std::make_unique<Impl>(mesh)) {
  const auto start = std::chrono::steady_clock::now();
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw Error("Embree: cannot create a device");
  impl_->scene = rtcNewScene(impl_->device);
  if (!mesh.triangles.empty()) {
    RTCGeometry geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree reads vertices with 16-byte loads: the shared buffer must be readable 4 bytes past
    // the last point, so it gets a copy with one spare element.
    auto* points = static_cast<openvdb::Vec3f*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, sizeof(openvdb::Vec3f), mesh.points.size()));
    std::copy(mesh.points.begin(), mesh.points.end(), points);
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, mesh.triangles.data(), 0,
                               sizeof(openvdb::Vec3I), mesh.triangles.size());
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(impl_->scene, geometry);
    rtcReleaseGeometry(geometry);
  }
  rtcCommitScene(impl_->scene);
  buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

SurfaceRenderer::~SurfaceRenderer() = default;

Image SurfaceRenderer::render(const Camera& camera, const RenderSettings& settings, const Rgba& colour) const {
  validateRenderSettings(settings);
  const int width = std::max(1, int(std::lround(settings.width * settings.resolutionScale)));
  const int height = std::max(1, int(std::lround(settings.height * settings.resolutionScale)));
  Image image(width, height);
  const RayGenerator rays(camera, width, height);
  const Shading& shading = settings.shading;
  tbb::parallel_for(0, height, [&](int y) {
    for (int x = 0; x < width; ++x) {
      const Ray ray = rays(x + 0.5, y + 0.5);
      float distance;
      Vec3d normal;
      if (!impl_->intersect(ray, distance, normal)) continue;
      const Vec3d view = -ray.direction;
      const Vec3d light = shading.lightDirection ? shading.lightDirection->unitSafe() : view;
      const Vec3d halfway = (light + view).unitSafe();
      const float diffuse = float(std::abs(normal.dot(light)));
      const float specular = shading.specular * std::pow(float(std::abs(normal.dot(halfway))), shading.shininess);
      const float lit = shading.enabled ? shading.ambient + shading.diffuse * diffuse : 1.0f;
      const float shine = shading.enabled ? specular : 0.0f;
      image.at(x, y) = Rgba{std::min(1.0f, colour.r * lit + shine), std::min(1.0f, colour.g * lit + shine),
                            std::min(1.0f, colour.b * lit + shine), 1.0f};
      image.depth[size_t(y) * size_t(width) + size_t(x)] = distance;
    }
  });
  return image;
}

std::optional<Vec3d> SurfaceRenderer::pick(const Camera& camera, int width, int height, double x, double y) const {
  const Ray ray = RayGenerator(camera, width, height)(x, y);
  float distance;
  Vec3d normal;
  if (!impl_->intersect(ray, distance, normal)) return std::nullopt;
  return ray.origin + ray.direction * double(distance);
}

}  // namespace voxlens
