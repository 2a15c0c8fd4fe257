#pragma once

// Renders D-masks as the geometry spec defines them: the silhouette (a pixel
// is inside when its ray hits any triangle) cropped to its tight bounding box,
// padded to a centred square and resampled to S×S by area (a pixel is set
// when at least half of it is covered).
//
// The crop is computed before tracing, from the projected vertices (the
// silhouette's bounding box is theirs), and rays go straight into the square:
// first a quincunx of pixel corners and centres, then n×n stratified samples
// in each pixel whose five samples disagree; a pixel whose five samples agree
// is taken as fully in or out. Features narrower than half a pixel between
// samples can be missed, which the half-coverage rule would mostly drop anyway.

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "renderer/camera.h"
#include "renderer/mesh.h"
#include "renderer/raycaster.h"

namespace dmask {

struct DMaskOptions {
  GridSpec grid;          // 9 × 5
  int mask_size = 128;    // S
  double distance = 2.5;  // camera distance in bounding-sphere radii; > 1
  int supersampling = 4;  // n: n×n samples in a border pixel

  absl::Status Check() const;
  size_t mask_bytes() const;  // one packed mask
  size_t grid_bytes() const;  // all views of one model
};

struct RenderCounters {
  int64_t views = 0;
  int64_t rays = 0;
};

// Per-thread scratch for rendering; reuse one per worker so no view
// allocates. Not thread safe; the RayCaster it reads is.
class DMaskRenderer {
 public:
  explicit DMaskRenderer(const DMaskOptions& options);

  const DMaskOptions& options() const { return options_; }

  // Renders the view at (azimuth, elevation) degrees into `packed`
  // (options().mask_bytes() bytes), the camera turned by `inplane_deg` about
  // its axis (CameraFrame::Spec; the grid's views have none). `mesh` is the
  // normalized mesh `caster` was built from.
  void RenderView(const RayCaster& caster, const TriangleMesh& mesh, double azimuth_deg,
                  double elevation_deg, uint8_t* packed, double inplane_deg = 0.0);

  // The same in two steps, for many views of one mesh: Prepare() copies its
  // vertices into structure-of-arrays form (so that the per-view crop, a
  // projection of every vertex, vectorizes); RenderPrepared() renders a view.
  void Prepare(const TriangleMesh& mesh);
  void RenderPrepared(const RayCaster& caster, double azimuth_deg, double elevation_deg,
                      uint8_t* packed, double inplane_deg = 0.0);
  // The same from any camera outside the unit sphere (after Prepare()), e.g.
  // CameraFrame::Spec at another distance than options().distance.
  void RenderFrom(const RayCaster& caster, const CameraFrame& camera, uint8_t* packed);

  // A box on the camera's image plane (z = 1 along forward; x along right,
  // y along up).
  struct ImageBox {
    double x_low = 0, x_high = 0, y_low = 0, y_high = 0;
  };
  // The prepared mesh's tight box seen from `camera` (its vertices'
  // projections).
  ImageBox ProjectedBox(const CameraFrame& camera) const;
  // Renders the square of `side` whose top-left corner is (left, top) on the
  // image plane at S×S, as RenderFrom() renders its crop: RenderFrom() is
  // RenderWindow() on the ProjectedBox() padded to a centred square. Parts of
  // the object outside the square are cut off.
  void RenderWindow(const RayCaster& caster, const CameraFrame& camera, double left, double top,
                    double side, uint8_t* packed);

  // Every view of the grid, view index = GridSpec::ViewIndex, into `packed`
  // (options().grid_bytes() bytes).
  void RenderGrid(const RayCaster& caster, const TriangleMesh& mesh, uint8_t* packed);

  const RenderCounters& counters() const { return counters_; }

  // Benchmarks only: when set, every traced ray is appended as (origin xyz,
  // direction xyz), so other ray casters can be timed on exactly these rays.
  void set_ray_log(std::vector<float>* log) { ray_log_ = log; }

 private:
  // Traces `count` rays from the camera along forward + x·right + y·up with
  // x, y from `xs`, `ys`; writes 1/0 into `hits`.
  void Trace(const RayCaster& caster, int count, const float* xs, const float* ys, uint8_t* hits);

  const DMaskOptions options_;
  RenderCounters counters_;
  std::vector<float>* ray_log_ = nullptr;
  // Camera of the view being rendered (float, as Embree takes it).
  float origin_[3] = {0, 0, 0};
  float forward_[3] = {0, 0, 0};
  float right_[3] = {0, 0, 0};
  float up_[3] = {0, 0, 0};
  // Scratch, sized once.
  std::vector<float> xs_, ys_;
  std::vector<float> vertex_x_, vertex_y_, vertex_z_;
  std::vector<uint8_t> corner_hits_, center_hits_, sample_hits_;
  std::vector<int32_t> border_pixels_;
};

// Renders a whole grid for one mesh with `threads` workers over the views.
absl::Status RenderDMaskGrid(const TriangleMesh& mesh, const DMaskOptions& options, int threads,
                             std::vector<uint8_t>* packed, RenderCounters* counters = nullptr);

}  // namespace dmask
