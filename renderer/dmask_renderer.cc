#include "renderer/dmask_renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

absl::Status DMaskOptions::Check() const {
  DMASK_RETURN_IF_ERROR(grid.Check());
  DMASK_RETURN_IF_ERROR(CheckMaskSize(mask_size, "mask size"));
  if (!(distance > 1.0) || !std::isfinite(distance) || distance > 1000.0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "distance must be in (1, 1000] bounding-sphere radii (the camera must be outside "
        "the object), got ",
        distance));
  }
  if (supersampling < 1 || supersampling > 16) {
    return absl::InvalidArgumentError(
        absl::StrCat("supersampling must be in 1..16, got ", supersampling));
  }
  return absl::OkStatus();
}

size_t DMaskOptions::mask_bytes() const { return PackedMaskBytes(mask_size); }

size_t DMaskOptions::grid_bytes() const { return mask_bytes() * static_cast<size_t>(grid.views()); }

DMaskRenderer::DMaskRenderer(const DMaskOptions& options) : options_(options) {
  const size_t size = static_cast<size_t>(options.mask_size);
  const size_t samples =
      static_cast<size_t>(options.supersampling) * static_cast<size_t>(options.supersampling);
  const size_t most_rays = std::max((size + 1) * (size + 1), size * size * samples);
  xs_.resize(most_rays);
  ys_.resize(most_rays);
  corner_hits_.resize((size + 1) * (size + 1));
  center_hits_.resize(size * size);
  sample_hits_.resize(size * size * samples);
  border_pixels_.reserve(size * size);
}

namespace {

// One packet width's tracing loop; `Packet` is RTCRay8 or RTCRay16.
template <int kWidth, typename Packet, typename Occluded>
void TracePackets(RTCScene scene, Occluded occluded, int count, const float* xs, const float* ys,
                  const float origin[3], const float forward[3], const float right[3],
                  const float up[3], std::vector<float>* ray_log, uint8_t* hits) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) int valid[kWidth];
  Packet packet;
  for (int k = 0; k < kWidth; ++k) {
    packet.org_x[k] = origin[0];
    packet.org_y[k] = origin[1];
    packet.org_z[k] = origin[2];
    packet.time[k] = 0.0f;
    packet.mask[k] = 0xFFFFFFFFu;
    packet.id[k] = static_cast<unsigned>(k);
    packet.flags[k] = 0;
  }
  for (int start = 0; start < count; start += kWidth) {
    const int lanes = std::min(kWidth, count - start);
    for (int k = 0; k < kWidth; ++k) {
      const int index = start + std::min(k, lanes - 1);
      const float x = xs[index];
      const float y = ys[index];
      valid[k] = k < lanes ? -1 : 0;
      packet.dir_x[k] = forward[0] + x * right[0] + y * up[0];
      packet.dir_y[k] = forward[1] + x * right[1] + y * up[1];
      packet.dir_z[k] = forward[2] + x * right[2] + y * up[2];
      packet.tnear[k] = 0.0f;
      packet.tfar[k] = std::numeric_limits<float>::infinity();
    }
    if (ray_log != nullptr) {
      for (int k = 0; k < lanes; ++k) {
        ray_log->insert(ray_log->end(), {packet.org_x[k], packet.org_y[k], packet.org_z[k],
                                         packet.dir_x[k], packet.dir_y[k], packet.dir_z[k]});
      }
    }
    occluded(valid, scene, &context, &packet);
    for (int k = 0; k < lanes; ++k) hits[start + k] = packet.tfar[k] < 0.0f ? 1 : 0;
  }
}

// 16-wide packets where the CPU has AVX-512 (measured ~10% faster than
// 8-wide there, bench/RESULTS.md); 8-wide elsewhere.
bool UseSixteenWidePackets() {
  static const bool kAvx512 = __builtin_cpu_supports("avx512f");
  return kAvx512;
}

}  // namespace

void DMaskRenderer::Trace(const RayCaster& caster, int count, const float* xs, const float* ys,
                          uint8_t* hits) {
  if (UseSixteenWidePackets()) {
    TracePackets<16, RTCRay16>(caster.scene(), rtcOccluded16, count, xs, ys, origin_, forward_,
                               right_, up_, ray_log_, hits);
  } else {
    TracePackets<8, RTCRay8>(caster.scene(), rtcOccluded8, count, xs, ys, origin_, forward_, right_,
                             up_, ray_log_, hits);
  }
  counters_.rays += count;
}

void DMaskRenderer::Prepare(const TriangleMesh& mesh) {
  const size_t count = mesh.vertices.size();
  vertex_x_.resize(count);
  vertex_y_.resize(count);
  vertex_z_.resize(count);
  for (size_t v = 0; v < count; ++v) {
    vertex_x_[v] = mesh.vertices[v].x();
    vertex_y_[v] = mesh.vertices[v].y();
    vertex_z_[v] = mesh.vertices[v].z();
  }
}

void DMaskRenderer::RenderView(const RayCaster& caster, const TriangleMesh& mesh,
                               double azimuth_deg, double elevation_deg, uint8_t* packed,
                               double inplane_deg) {
  Prepare(mesh);
  RenderPrepared(caster, azimuth_deg, elevation_deg, packed, inplane_deg);
}

void DMaskRenderer::RenderPrepared(const RayCaster& caster, double azimuth_deg,
                                   double elevation_deg, uint8_t* packed, double inplane_deg) {
  RenderFrom(caster, CameraFrame::Spec(azimuth_deg, elevation_deg, options_.distance, inplane_deg),
             packed);
}

void DMaskRenderer::RenderFrom(const RayCaster& caster, const CameraFrame& camera,
                               uint8_t* packed) {
  const ImageBox box = ProjectedBox(camera);
  // RenderWindow() leaves the mask empty when the box is (no vertices).
  const double side = std::max(box.x_high - box.x_low, box.y_high - box.y_low);
  RenderWindow(caster, camera, 0.5 * (box.x_low + box.x_high) - 0.5 * side,
               0.5 * (box.y_low + box.y_high) + 0.5 * side, side, packed);
}

DMaskRenderer::ImageBox DMaskRenderer::ProjectedBox(const CameraFrame& camera) const {
  // The silhouette's tight box on the image plane (z = 1 along forward). The
  // camera is outside the unit sphere, so every depth is positive.
  float x_low = std::numeric_limits<float>::infinity(), x_high = -x_low;
  float y_low = x_low, y_high = -x_low;
  const size_t count = vertex_x_.size();
  const float* vx = vertex_x_.data();
  const float* vy = vertex_y_.data();
  const float* vz = vertex_z_.data();
  const Eigen::Vector3f o = camera.position.cast<float>(), f = camera.forward.cast<float>(),
                        r = camera.right.cast<float>(), u = camera.up.cast<float>();
  const float ox = o.x(), oy = o.y(), oz = o.z(), fx = f.x(), fy = f.y(), fz = f.z();
  const float rx = r.x(), ry = r.y(), rz = r.z(), ux = u.x(), uy = u.y(), uz = u.z();
  for (size_t v = 0; v < count; ++v) {
    const float qx = vx[v] - ox, qy = vy[v] - oy, qz = vz[v] - oz;
    const float inverse_depth = 1.0f / (qx * fx + qy * fy + qz * fz);
    const float x = (qx * rx + qy * ry + qz * rz) * inverse_depth;
    const float y = (qx * ux + qy * uy + qz * uz) * inverse_depth;
    x_low = std::min(x_low, x);
    x_high = std::max(x_high, x);
    y_low = std::min(y_low, y);
    y_high = std::max(y_high, y);
  }
  return {x_low, x_high, y_low, y_high};
}

void DMaskRenderer::RenderWindow(const RayCaster& caster, const CameraFrame& camera, double left,
                                 double top, double side, uint8_t* packed) {
  const int size = options_.mask_size;
  std::memset(packed, 0, options_.mask_bytes());
  ++counters_.views;
  for (int axis = 0; axis < 3; ++axis) {
    origin_[axis] = static_cast<float>(camera.position[axis]);
    forward_[axis] = static_cast<float>(camera.forward[axis]);
    right_[axis] = static_cast<float>(camera.right[axis]);
    up_[axis] = static_cast<float>(camera.up[axis]);
  }
  if (!(side > 0.0) || !std::isfinite(side)) return;
  const double pixel = side / size;

  // Pixel corners, then pixel centres.
  const int corners = (size + 1) * (size + 1);
  for (int row = 0, k = 0; row <= size; ++row) {
    for (int column = 0; column <= size; ++column, ++k) {
      xs_[k] = static_cast<float>(left + column * pixel);
      ys_[k] = static_cast<float>(top - row * pixel);
    }
  }
  Trace(caster, corners, xs_.data(), ys_.data(), corner_hits_.data());
  for (int row = 0, k = 0; row < size; ++row) {
    for (int column = 0; column < size; ++column, ++k) {
      xs_[k] = static_cast<float>(left + (column + 0.5) * pixel);
      ys_[k] = static_cast<float>(top - (row + 0.5) * pixel);
    }
  }
  Trace(caster, size * size, xs_.data(), ys_.data(), center_hits_.data());

  auto set_bit = [packed, size](int row, int column) {
    const size_t bit =
        static_cast<size_t>(row) * static_cast<size_t>(size) + static_cast<size_t>(column);
    packed[bit >> 3] |= static_cast<uint8_t>(0x80u >> (bit & 7));
  };
  border_pixels_.clear();
  for (int row = 0; row < size; ++row) {
    const uint8_t* above = &corner_hits_[static_cast<size_t>(row) * (size + 1)];
    const uint8_t* below = above + (size + 1);
    for (int column = 0; column < size; ++column) {
      const int hits = above[column] + above[column + 1] + below[column] + below[column + 1] +
                       center_hits_[static_cast<size_t>(row) * size + column];
      if (hits == 5) {
        set_bit(row, column);
      } else if (hits > 0) {
        border_pixels_.push_back(row * size + column);
      }
    }
  }
  if (border_pixels_.empty()) return;

  // n×n stratified samples in each border pixel; set at half coverage.
  const int n = options_.supersampling;
  const int per_pixel = n * n;
  int k = 0;
  for (const int32_t index : border_pixels_) {
    const int row = index / size;
    const int column = index % size;
    for (int b = 0; b < n; ++b) {
      const float y = static_cast<float>(top - (row + (b + 0.5) / n) * pixel);
      for (int a = 0; a < n; ++a, ++k) {
        xs_[k] = static_cast<float>(left + (column + (a + 0.5) / n) * pixel);
        ys_[k] = y;
      }
    }
  }
  Trace(caster, k, xs_.data(), ys_.data(), sample_hits_.data());
  for (size_t p = 0; p < border_pixels_.size(); ++p) {
    const uint8_t* hits = &sample_hits_[p * static_cast<size_t>(per_pixel)];
    int covered = 0;
    for (int s = 0; s < per_pixel; ++s) covered += hits[s];
    if (2 * covered >= per_pixel) {
      set_bit(border_pixels_[p] / size, border_pixels_[p] % size);
    }
  }
}

void DMaskRenderer::RenderGrid(const RayCaster& caster, const TriangleMesh& mesh, uint8_t* packed) {
  const GridSpec& grid = options_.grid;
  Prepare(mesh);
  for (int a = 0; a < grid.azimuth_bins; ++a) {
    for (int e = 0; e < grid.elevation_bins; ++e) {
      RenderPrepared(caster, grid.AzimuthCenter(a), grid.ElevationCenter(e),
                     packed + options_.mask_bytes() * static_cast<size_t>(grid.ViewIndex(a, e)));
    }
  }
}

absl::Status RenderDMaskGrid(const TriangleMesh& mesh, const DMaskOptions& options, int threads,
                             std::vector<uint8_t>* packed, RenderCounters* counters) {
  DMASK_RETURN_IF_ERROR(options.Check());
  DMASK_ASSIGN_OR_RETURN(std::unique_ptr<RayCaster> caster, RayCaster::Create(mesh));
  packed->assign(options.grid_bytes(), 0);
  const GridSpec& grid = options.grid;
  threads = std::clamp(threads, 1, grid.views());
  std::vector<std::unique_ptr<DMaskRenderer>> renderers;
  renderers.reserve(static_cast<size_t>(threads));
  for (int t = 0; t < threads; ++t) {
    renderers.push_back(std::make_unique<DMaskRenderer>(options));
    renderers.back()->Prepare(mesh);
  }
  ParallelFor(grid.views(), threads, [&](int64_t view, int worker) {
    const int a = static_cast<int>(view) / grid.elevation_bins;
    const int e = static_cast<int>(view) % grid.elevation_bins;
    renderers[static_cast<size_t>(worker)]->RenderPrepared(
        *caster, grid.AzimuthCenter(a), grid.ElevationCenter(e),
        packed->data() + options.mask_bytes() * static_cast<size_t>(view));
  });
  if (counters != nullptr) {
    for (const auto& renderer : renderers) {
      counters->views += renderer->counters().views;
      counters->rays += renderer->counters().rays;
    }
  }
  return absl::OkStatus();
}

}  // namespace dmask
