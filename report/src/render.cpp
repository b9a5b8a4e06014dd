// The only file of osteon_report that includes Embree.
#include "osteon/report/render.h"

#include <Eigen/Geometry>
#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <limits>
#include <string>

#include "osteon/core/error.h"
#include "osteon/embree_device/device.h"
#include "osteon/report/svg_plot.h"

namespace osteon::report {
namespace {

// ColorBrewer RdBu, 11 classes, reversed so that negative values are blue (Brewer 2002,
// colorbrewer2.org).
constexpr std::array<std::array<std::uint8_t, 3>, 11> kRdBu = {{{5, 48, 97},
                                                                {33, 102, 172},
                                                                {67, 147, 195},
                                                                {146, 197, 222},
                                                                {209, 229, 240},
                                                                {247, 247, 247},
                                                                {253, 219, 199},
                                                                {244, 165, 130},
                                                                {214, 96, 77},
                                                                {178, 24, 43},
                                                                {103, 0, 31}}};
// viridis sampled at 10 evenly spaced positions (matplotlib's _cm_listed.py).
constexpr std::array<std::array<std::uint8_t, 3>, 10> kViridis = {{{0x44, 0x01, 0x54},
                                                                   {0x48, 0x28, 0x78},
                                                                   {0x3e, 0x49, 0x89},
                                                                   {0x31, 0x68, 0x8e},
                                                                   {0x26, 0x82, 0x8e},
                                                                   {0x1f, 0x9e, 0x89},
                                                                   {0x35, 0xb7, 0x79},
                                                                   {0x6e, 0xce, 0x58},
                                                                   {0xb5, 0xde, 0x2b},
                                                                   {0xfd, 0xe7, 0x25}}};

template <std::size_t N>
std::array<std::uint8_t, 3> interpolate(const std::array<std::array<std::uint8_t, 3>, N>& table, double t) {
  if (!(t >= 0)) t = 0;  // also catches NaN
  if (t > 1) t = 1;
  const double s = t * static_cast<double>(N - 1);
  const std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(s), N - 2);
  const double f = s - static_cast<double>(i);
  std::array<std::uint8_t, 3> c{};
  for (int k = 0; k < 3; ++k) {
    c[k] = static_cast<std::uint8_t>(std::lround((1 - f) * table[i][k] + f * table[i + 1][k]));
  }
  return c;
}

// sRGB transfer function (IEC 61966-2-1): shading is computed in linear light.
double linear_to_srgb(double v) {
  v = std::clamp(v, 0.0, 1.0);
  return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
}

void check_options(const RenderOptions& o) {
  if (o.width_px < 1 || o.height_px < 1 || o.width_px > 8192 || o.height_px > 8192) {
    throw InvalidInput("report::MeshRenderer: image size must be 1..8192 px on each side");
  }
  if (o.samples_per_axis < 1 || o.samples_per_axis > 8) {
    throw InvalidInput("report::MeshRenderer: samples_per_axis must be 1..8");
  }
  if (!(o.margin >= 0) || !std::isfinite(o.margin)) throw InvalidInput("report::MeshRenderer: margin must be >= 0");
  if (!(o.ambient >= 0 && o.ambient < 1)) throw InvalidInput("report::MeshRenderer: ambient must be in [0, 1)");
  if (!(o.albedo > 0 && o.albedo <= 1)) throw InvalidInput("report::MeshRenderer: albedo must be in (0, 1]");
  if (!(o.scalar_shading >= 0 && o.scalar_shading <= 1)) {
    throw InvalidInput("report::MeshRenderer: scalar_shading must be in [0, 1]");
  }
}

// The camera basis of a view: d toward the camera, up and right in the image plane.
struct Basis {
  Eigen::Vector3d d, up, right;
};
Basis camera_basis(const View& view) {
  const double dn = view.toward_camera.norm();
  if (!(dn > 0) || !std::isfinite(dn)) {
    throw InvalidInput("report::MeshRenderer: view '" + view.name + "' has a zero or non-finite direction");
  }
  Basis b;
  b.d = view.toward_camera / dn;
  b.up = view.up - view.up.dot(b.d) * b.d;
  const double un = b.up.norm();
  if (!(un > 1e-9 * std::max(1.0, view.up.norm())) || !std::isfinite(un)) {
    throw InvalidInput("report::MeshRenderer: view '" + view.name + "' has an up vector parallel to its direction");
  }
  b.up /= un;
  b.right = b.up.cross(b.d);
  return b;
}

}  // namespace

std::vector<View> axis_views() {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY(), z = Eigen::Vector3d::UnitZ();
  return {{"+x", x, z}, {"-x", -x, z}, {"+y", y, z}, {"-y", -y, z}, {"+z", z, y}, {"-z", -z, y}};
}

std::vector<View> frame_views(const Eigen::Matrix3d& world_from_frame, const std::array<std::string, 3>& axis_names) {
  if (!world_from_frame.allFinite() ||
      !(world_from_frame.transpose() * world_from_frame).isApprox(Eigen::Matrix3d::Identity(), 1e-6)) {
    throw InvalidInput("report::frame_views: the frame's columns must be orthonormal unit axes");
  }
  const Eigen::Vector3d e1 = world_from_frame.col(0), e2 = world_from_frame.col(1), e3 = world_from_frame.col(2);
  return {{"+" + axis_names[1], e2, e1}, {"-" + axis_names[1], -e2, e1}, {"+" + axis_names[2], e3, e1},
          {"-" + axis_names[2], -e3, e1}, {"+" + axis_names[0], e1, e3},  {"-" + axis_names[0], -e1, e3}};
}

ColorRange resolve_range(const ColorScale& scale, const Eigen::Ref<const Eigen::VectorXd>& values) {
  for (const auto& bound : {scale.min, scale.max}) {
    if (bound && !std::isfinite(*bound)) throw InvalidInput("report::ColorScale: a given bound is NaN or inf");
  }
  if (scale.min && scale.max && *scale.min > *scale.max) {
    throw InvalidInput("report::ColorScale: min " + format_number(*scale.min) + " > max " + format_number(*scale.max));
  }
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, max_abs = 0;
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    const double v = values[i];
    if (!std::isfinite(v)) continue;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    max_abs = std::max(max_abs, std::abs(v));
  }
  ColorRange r;
  if (scale.kind == ColorMapKind::Diverging) {
    double m = max_abs;
    if (scale.min || scale.max) m = std::max(std::abs(scale.min.value_or(0)), std::abs(scale.max.value_or(0)));
    r.lo = -m;
    r.hi = m;
  } else {
    if (lo > hi) lo = hi = 0;  // no finite data
    r.lo = scale.min.value_or(lo);
    r.hi = scale.max.value_or(hi);
    if (r.lo > r.hi) r.hi = r.lo;  // one bound given beyond the data
  }
  return r;
}

std::array<std::uint8_t, 3> map_color(ColorMapKind kind, double t) {
  return kind == ColorMapKind::Diverging ? interpolate(kRdBu, t) : interpolate(kViridis, t);
}

std::array<std::uint8_t, 3> value_color(ColorMapKind kind, const ColorRange& range, double value) {
  if (!std::isfinite(value)) return kNoDataColor;
  const double t = range.hi > range.lo ? (value - range.lo) / (range.hi - range.lo) : 0.5;
  return map_color(kind, t);
}

std::string color_bar_svg(const ColorScale& scale, const ColorRange& range, bool show_no_data, int width_px,
                          int height_px) {
  if (width_px < 160 || height_px < 60) throw InvalidInput("report::color_bar_svg: the bar must be at least 160 × 60 px");
  if (!std::isfinite(range.lo) || !std::isfinite(range.hi) || range.lo > range.hi) {
    throw InvalidInput("report::color_bar_svg: the colour range must be finite with lo <= hi");
  }
  auto num = [](double v) {
    if (std::abs(v) < 0.005) v = 0;
    char text[32];
    const auto end = std::to_chars(text, text + sizeof text, v, std::chars_format::fixed, 2).ptr;
    return std::string(text, end);
  };
  const std::string title = scale.unit.empty() ? scale.label : scale.label + " [" + scale.unit + "]";
  const double tri = 12, left = 16 + tri, right = width_px - 16 - tri - (show_no_data ? 70 : 0);
  const double top = 24, bar_h = 16, bar_w = right - left;
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"osteon-colorbar\" viewBox=\"0 0 " +
                  std::to_string(width_px) + " " + std::to_string(height_px) + "\" width=\"" +
                  std::to_string(width_px) + "\" height=\"" + std::to_string(height_px) +
                  "\" role=\"img\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"12\">\n";
  s += "<title>Colour scale: " + xml_escape(title) + " from " + format_number(range.lo, 4) + " to " +
       format_number(range.hi, 4) + (scale.unit.empty() ? "" : " " + xml_escape(scale.unit)) +
       ", values beyond are clamped</title>\n";
  s += "<rect x=\"0\" y=\"0\" width=\"" + std::to_string(width_px) + "\" height=\"" + std::to_string(height_px) +
       "\" fill=\"#ffffff\"/>\n";
  s += "<text x=\"" + num(left) + "\" y=\"16\">" + xml_escape(title) + "</text>\n";
  // 128 flat cells: no gradient element, so no ids to collide and the same look everywhere.
  constexpr int kCells = 128;
  for (int i = 0; i < kCells; ++i) {
    const auto c = map_color(scale.kind, (i + 0.5) / kCells);
    char hex[8];
    std::snprintf(hex, sizeof hex, "#%02x%02x%02x", c[0], c[1], c[2]);
    s += "<rect x=\"" + num(left + bar_w * i / kCells) + "\" y=\"" + num(top) + "\" width=\"" +
         num(bar_w / kCells + 0.3) + "\" height=\"" + num(bar_h) + "\" fill=\"" + hex + "\"/>\n";
  }
  const auto c0 = map_color(scale.kind, 0), c1 = map_color(scale.kind, 1);
  char h0[8], h1[8];
  std::snprintf(h0, sizeof h0, "#%02x%02x%02x", c0[0], c0[1], c0[2]);
  std::snprintf(h1, sizeof h1, "#%02x%02x%02x", c1[0], c1[1], c1[2]);
  s += "<path class=\"clamp-low\" d=\"M" + num(left) + "," + num(top) + "L" + num(left - tri) + "," +
       num(top + bar_h / 2) + "L" + num(left) + "," + num(top + bar_h) + "Z\" fill=\"" + h0 + "\"/>\n";
  s += "<path class=\"clamp-high\" d=\"M" + num(right) + "," + num(top) + "L" + num(right + tri) + "," +
       num(top + bar_h / 2) + "L" + num(right) + "," + num(top + bar_h) + "Z\" fill=\"" + h1 + "\"/>\n";
  s += "<rect x=\"" + num(left) + "\" y=\"" + num(top) + "\" width=\"" + num(bar_w) + "\" height=\"" + num(bar_h) +
       "\" fill=\"none\" stroke=\"#333333\" stroke-width=\"0.8\"/>\n";
  if (range.hi > range.lo) {
    const Ticks t = nice_ticks(range.lo, range.hi, 6);
    for (double v : t.values) {
      if (v < range.lo - 1e-9 * t.step || v > range.hi + 1e-9 * t.step) continue;
      const double x = left + (v - range.lo) / (range.hi - range.lo) * bar_w;
      s += "<line x1=\"" + num(x) + "\" y1=\"" + num(top + bar_h) + "\" x2=\"" + num(x) + "\" y2=\"" +
           num(top + bar_h + 5) + "\" stroke=\"#333333\"/><text x=\"" + num(x) + "\" y=\"" + num(top + bar_h + 18) +
           "\" text-anchor=\"middle\">" + xml_escape(tick_label(t, v)) + "</text>\n";
    }
  } else {
    s += "<text x=\"" + num(left + bar_w / 2) + "\" y=\"" + num(top + bar_h + 18) + "\" text-anchor=\"middle\">" +
         xml_escape(format_number(range.lo, 4)) + " (constant)</text>\n";
  }
  if (show_no_data) {
    char hn[8];
    std::snprintf(hn, sizeof hn, "#%02x%02x%02x", kNoDataColor[0], kNoDataColor[1], kNoDataColor[2]);
    s += "<rect x=\"" + num(width_px - 70) + "\" y=\"" + num(top) + "\" width=\"16\" height=\"" + num(bar_h) +
         "\" fill=\"" + hn + "\" stroke=\"#333333\" stroke-width=\"0.8\"/><text x=\"" + num(width_px - 50) +
         "\" y=\"" + num(top + 12) + "\">no data</text>\n";
  }
  s += "</svg>\n";
  return s;
}

struct MeshRenderer::Impl {
  // Declaration order matters: the scene must be released before its device.
  embree_device::Device device{"report::MeshRenderer"};
  embree_device::Scene scene{device};
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0;
  Points3 normals;  // #V×3 unit (or zero when undefined)
  Triangles F;
  Eigen::Index n_vertices = 0;

  void throw_if_failed(const char* step) const { device.throw_if_failed(step); }

  // Shades every pixel with `shade(face, u, v, cos_theta, rgb)`; the pixel is the mean over
  // its S² sub-samples in a fixed order, so threads cannot change the result.
  template <typename Shade>
  RenderResult cast(const View& view, const RenderOptions& o, Shade shade) const;
};

MeshRenderer::MeshRenderer(const TriMesh& mesh) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (mesh.n_faces() == 0 || mesh.n_vertices() == 0) {
    throw InvalidInput("report::MeshRenderer: the mesh has no faces to render");
  }
  if (!mesh.V.allFinite()) throw InvalidInput("report::MeshRenderer: the mesh has NaN or inf vertex coordinates");
  const Eigen::Index nv = mesh.n_vertices();
  if (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= nv) {
    throw InvalidInput("report::MeshRenderer: a face index is outside [0, " + std::to_string(nv) + ")");
  }
  m.n_vertices = nv;
  m.F = mesh.F;
  const BoundingBox box = bounding_box(mesh.V);
  m.centre = 0.5 * (box.min_mm + box.max_mm);
  for (Eigen::Index v = 0; v < nv; ++v) m.radius = std::max(m.radius, (mesh.V.row(v).transpose() - m.centre).norm());
  if (!(m.radius > 0)) throw InvalidInput("report::MeshRenderer: every vertex is at one point");

  if (mesh.N.rows() == nv && mesh.N.allFinite()) {
    m.normals = mesh.N;
  } else {
    // Area-weighted vertex normals: the unnormalised face cross product carries twice the area.
    m.normals = Points3::Zero(nv, 3);
    for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
      const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
      const Eigen::RowVector3d n = (b - a).cross(c - a).transpose();
      for (int k = 0; k < 3; ++k) m.normals.row(mesh.F(f, k)) += n;
    }
  }
  for (Eigen::Index v = 0; v < nv; ++v) {
    const double len = m.normals.row(v).norm();
    m.normals.row(v) = len > 0 && std::isfinite(len) ? Eigen::RowVector3d(m.normals.row(v) / len)
                                                     : Eigen::RowVector3d::Zero();
  }

  rtcSetSceneBuildQuality(m.scene.get(), RTC_BUILD_QUALITY_HIGH);
  RTCGeometry geometry = rtcNewGeometry(m.device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
  m.throw_if_failed("creating a triangle geometry");
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                               3 * sizeof(float), static_cast<std::size_t>(nv)));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(unsigned),
                                                                 static_cast<std::size_t>(mesh.n_faces())));
  if (!vertices || !indices) {
    rtcReleaseGeometry(geometry);
    m.throw_if_failed("allocating geometry buffers");
    throw DependencyError("report::MeshRenderer: Embree returned no geometry buffer");
  }
  // Recentred before the cast to float: a bone in CT coordinates far from the origin would
  // otherwise lose its fine detail to single precision.
  for (Eigen::Index v = 0; v < nv; ++v) {
    for (int k = 0; k < 3; ++k) vertices[3 * v + k] = static_cast<float>(mesh.V(v, k) - m.centre[k]);
  }
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    for (int k = 0; k < 3; ++k) indices[3 * f + k] = static_cast<unsigned>(mesh.F(f, k));
  }
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(m.scene.get(), geometry);
  rtcReleaseGeometry(geometry);  // the scene keeps its own reference
  m.throw_if_failed("attaching the geometry");
  rtcCommitScene(m.scene.get());
  m.throw_if_failed("building the BVH");
}

MeshRenderer::~MeshRenderer() = default;
MeshRenderer::MeshRenderer(MeshRenderer&&) noexcept = default;
MeshRenderer& MeshRenderer::operator=(MeshRenderer&&) noexcept = default;

Eigen::Vector3d MeshRenderer::centre_mm() const { return impl_->centre; }
double MeshRenderer::radius_mm() const { return impl_->radius; }

double MeshRenderer::pixel_size_mm(const RenderOptions& options) const {
  check_options(options);
  return 2 * impl_->radius * (1 + options.margin) / std::min(options.width_px, options.height_px);
}

template <typename Shade>
RenderResult MeshRenderer::Impl::cast(const View& view, const RenderOptions& o, Shade shade) const {
  const Basis b = camera_basis(view);
  const double pixel = 2 * radius * (1 + o.margin) / std::min(o.width_px, o.height_px);
  const int S = o.samples_per_axis;
  // Start rays outside the bounding sphere; tnear 0 then cannot clip the mesh.
  const Eigen::Vector3d start = 2.0 * radius * b.d;
  const float dir[3] = {static_cast<float>(-b.d.x()), static_cast<float>(-b.d.y()), static_cast<float>(-b.d.z())};
  RenderResult result;
  result.image = Image(o.width_px, o.height_px);
  std::vector<std::uint8_t> covered(static_cast<std::size_t>(o.width_px) * o.height_px, 0);
  const bool white = o.background == Background::White;

  tbb::parallel_for(tbb::blocked_range<int>(0, o.height_px, 4), [&](const tbb::blocked_range<int>& rows) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (int y = rows.begin(); y < rows.end(); ++y) {
      for (int x = 0; x < o.width_px; ++x) {
        double sum[3] = {0, 0, 0};
        int hits = 0;
        for (int sy = 0; sy < S; ++sy) {
          for (int sx = 0; sx < S; ++sx) {
            const double u = (x + (sx + 0.5) / S - 0.5 * o.width_px) * pixel;
            const double v = (0.5 * o.height_px - (y + (sy + 0.5) / S)) * pixel;
            const Eigen::Vector3d org = start + u * b.right + v * b.up;
            RTCRayHit q;
            q.ray.org_x = static_cast<float>(org.x());
            q.ray.org_y = static_cast<float>(org.y());
            q.ray.org_z = static_cast<float>(org.z());
            q.ray.dir_x = dir[0];
            q.ray.dir_y = dir[1];
            q.ray.dir_z = dir[2];
            q.ray.tnear = 0.0f;
            q.ray.tfar = std::numeric_limits<float>::infinity();
            q.ray.time = 0.0f;
            // Debian's Embree is built with ray masks: a mask of 0 would hit nothing.
            q.ray.mask = 0xFFFFFFFFu;
            q.ray.id = 0;
            q.ray.flags = 0;
            q.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            q.hit.primID = RTC_INVALID_GEOMETRY_ID;
            q.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene.get(), &context, &q);
            if (q.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
            const auto f = static_cast<Eigen::Index>(q.hit.primID);
            const double bu = q.hit.u, bv = q.hit.v, bw = 1 - bu - bv;
            Eigen::Vector3d n = bw * normals.row(F(f, 0)).transpose() + bu * normals.row(F(f, 1)).transpose() +
                                bv * normals.row(F(f, 2)).transpose();
            double len = n.norm();
            if (!(len > 1e-12)) {
              n = Eigen::Vector3d(q.hit.Ng_x, q.hit.Ng_y, q.hit.Ng_z);
              len = n.norm();
            }
            // Two-sided: open scans show their inside, which should not render black.
            const double cos_theta = len > 0 ? std::min(1.0, std::abs(n.dot(b.d)) / len) : 1.0;
            double rgb[3];
            shade(f, bu, bv, cos_theta, rgb);
            for (int k = 0; k < 3; ++k) sum[k] += rgb[k];
            ++hits;
          }
        }
        std::uint8_t* p = result.image.pixel(x, y);
        const double n_samples = S * S;
        if (hits > 0) covered[static_cast<std::size_t>(y) * o.width_px + x] = 1;
        for (int k = 0; k < 3; ++k) {
          const double c = white ? (sum[k] + (n_samples - hits) * 255.0) / n_samples : (hits ? sum[k] / hits : 0.0);
          p[k] = static_cast<std::uint8_t>(std::lround(std::clamp(c, 0.0, 255.0)));
        }
        p[3] = white ? 255 : static_cast<std::uint8_t>(std::lround(255.0 * hits / n_samples));
      }
    }
  });
  throw_if_failed("casting rays");
  for (const std::uint8_t c : covered) result.n_covered_pixels += c;
  return result;
}

RenderResult MeshRenderer::render(const View& view, const RenderOptions& options) const {
  check_options(options);
  const double ambient = options.ambient, albedo = options.albedo;
  return impl_->cast(view, options, [&](Eigen::Index, double, double, double cos_theta, double rgb[3]) {
    const double g = 255.0 * linear_to_srgb(albedo * (ambient + (1 - ambient) * cos_theta));
    rgb[0] = rgb[1] = rgb[2] = g;
  });
}

RenderResult MeshRenderer::render_scalar(const View& view, const Eigen::Ref<const Eigen::VectorXd>& values,
                                         const ColorScale& scale, const RenderOptions& options) const {
  check_options(options);
  if (values.size() != impl_->n_vertices) {
    throw InvalidInput("report::MeshRenderer: " + std::to_string(values.size()) + " scalar values for " +
                       std::to_string(impl_->n_vertices) + " vertices");
  }
  const ColorRange range = resolve_range(scale, values);
  const double strength = options.scalar_shading;
  const Triangles& F = impl_->F;
  RenderResult result = impl_->cast(view, options, [&](Eigen::Index f, double u, double v, double cos_theta, double rgb[3]) {
    const double s0 = values[F(f, 0)], s1 = values[F(f, 1)], s2 = values[F(f, 2)];
    const double s = (1 - u - v) * s0 + u * s1 + v * s2;
    const auto c = std::isfinite(s) ? value_color(scale.kind, range, s) : kNoDataColor;
    const double k = 1 - strength * (1 - cos_theta);
    for (int i = 0; i < 3; ++i) rgb[i] = k * c[i];
  });
  result.range = range;
  Eigen::Index n_bad = 0;
  for (Eigen::Index i = 0; i < values.size(); ++i) n_bad += !std::isfinite(values[i]);
  if (n_bad > 0) {
    result.diagnostics.push_back({"render.no_data", std::to_string(n_bad) + " of " + std::to_string(values.size()) +
                                                        " vertices have a NaN or inf value; their triangles are grey"});
  }
  return result;
}

}  // namespace osteon::report
