#include "pose/refine.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "index/query_mask.h"
#include "pose/pose_query.h"
#include "renderer/mask.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr double kLowestElevation = -20, kHighestElevation = 89;

DMaskOptions RendererOptions(const RefineOptions& options) {
  DMaskOptions render;
  render.mask_size = options.mask_size;
  render.distance = options.distance;
  return render;
}

// The pixels of an S×S normalized mask that its box covers (the box padded
// to a centred square), packed; a pixel counts when its centre is inside.
std::vector<uint8_t> BoxPixels(const MaskCut& cut, int size) {
  const double side = std::max(cut.width, cut.height);
  const double x0 = 0.5 * (side - cut.width) * size / side;
  const double x1 = size - x0;
  const double y0 = 0.5 * (side - cut.height) * size / side;
  const double y1 = size - y0;
  cv::Mat1b inside(size, size, uint8_t{0});
  for (int row = 0; row < size; ++row) {
    for (int column = 0; column < size; ++column) {
      if (column + 0.5 > x0 && column + 0.5 < x1 && row + 0.5 > y0 && row + 0.5 < y1) {
        inside(row, column) = 1;
      }
    }
  }
  std::vector<uint8_t> packed(PackedMaskBytes(size));
  PackMask(inside, packed.data());
  return packed;
}

}  // namespace

absl::Status RefineOptions::Check() const {
  DMASK_RETURN_IF_ERROR(CheckMaskSize(mask_size, "refine mask_size"));
  if (mask_size % 8 != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("refine mask_size must be a multiple of 8, got ", mask_size));
  }
  for (const auto& [value, name] : {std::pair{azimuth_step, "azimuth_step"},
                                    {elevation_step, "elevation_step"},
                                    {inplane_step, "inplane_step"},
                                    {final_step, "final_step"}}) {
    if (!(value > 0)) {
      return absl::InvalidArgumentError(absl::StrCat("refine ", name, " must be > 0"));
    }
  }
  if (!(azimuth_window >= 0) || !(elevation_window >= 0) || !(inplane_window >= 0)) {
    return absl::InvalidArgumentError("refine windows must be >= 0");
  }
  if (max_renders < 1) return absl::InvalidArgumentError("refine max_renders must be >= 1");
  if (!(distance > 1)) return absl::InvalidArgumentError("refine distance must be > 1");
  if (!(min_distance > 1) || !(max_distance >= min_distance) || !std::isfinite(max_distance) ||
      !(distance >= min_distance && distance <= max_distance)) {
    return absl::InvalidArgumentError(
        "refine distances need 1 < min_distance <= distance <= max_distance < inf");
  }
  if (!(distance_step > 0)) return absl::InvalidArgumentError("refine distance_step must be > 0");
  return absl::OkStatus();
}

PoseRefiner::PoseRefiner(const RefineOptions& options)
    : options_(options),
      renderer_(RendererOptions(options)),
      rendered_(RendererOptions(options).mask_bytes()) {}

double PoseRefiner::Overlap(const ModelMesh& model, const uint8_t* query, const ViewAngles& angles,
                            double distance) {
  ++renders_;
  const CameraFrame camera =
      CameraFrame::Spec(angles.azimuth_deg, angles.elevation_deg, distance, angles.inplane_deg);
  if (!cut_.any()) {
    renderer_.RenderFrom(*model.caster, camera, rendered_.data());
  } else {
    const DMaskRenderer::ImageBox box = renderer_.ProjectedBox(camera);
    // The image plane's y points up: the window is cut with y negated.
    const CutWindow window = WindowForCut(box.x_low, box.x_high, -box.y_high, -box.y_low, cut_);
    renderer_.RenderWindow(*model.caster, camera, window.left, -window.top, window.side,
                           rendered_.data());
    for (size_t i = 0; i < rendered_.size(); ++i) rendered_[i] &= inside_box_[i];
  }
  // The query is never empty, so neither is the union.
  return PackedMaskIou(rendered_.data(), query, rendered_.size());
}

void PoseRefiner::Begin(const ModelMesh& model, const MaskCut& cut) {
  renders_ = 0;
  cut_ = cut.width > 0 && cut.height > 0 ? cut : MaskCut();
  if (cut_.any()) inside_box_ = BoxPixels(cut_, options_.mask_size);
  renderer_.Prepare(model.mesh);
}

RefinedPose PoseRefiner::Score(const ModelMesh& model, const uint8_t* query,
                               const ViewAngles& angles, double distance, const MaskCut& cut) {
  Begin(model, cut);
  RefinedPose pose;
  pose.angles = angles;
  pose.angles.azimuth_deg = WrapAzimuth(angles.azimuth_deg);
  pose.distance = distance;
  pose.iou = Overlap(model, query, pose.angles, distance);
  pose.renders = renders_;
  return pose;
}

RefinedPose PoseRefiner::Refine(const ModelMesh& model, const uint8_t* query, double azimuth_deg,
                                double elevation_deg, const MaskCut& cut) {
  Begin(model, cut);
  RefinedPose best;
  best.iou = -1;
  best.distance = options_.distance;
  auto consider = [&](ViewAngles angles, double distance) {
    angles.azimuth_deg = std::clamp(angles.azimuth_deg, azimuth_deg - options_.azimuth_window,
                                    azimuth_deg + options_.azimuth_window);
    angles.elevation_deg =
        std::clamp(std::clamp(angles.elevation_deg, elevation_deg - options_.elevation_window,
                              elevation_deg + options_.elevation_window),
                   kLowestElevation, kHighestElevation);
    angles.inplane_deg =
        std::clamp(angles.inplane_deg, -options_.inplane_window, options_.inplane_window);
    distance = std::clamp(distance, options_.min_distance, options_.max_distance);
    const double iou = Overlap(model, query, angles, distance);
    if (iou <= best.iou) return false;
    best.angles = angles;
    best.distance = distance;
    best.iou = iou;
    return true;
  };

  const int azimuth_steps = static_cast<int>(options_.azimuth_window / options_.azimuth_step);
  const int elevation_steps = static_cast<int>(options_.elevation_window / options_.elevation_step);
  for (int a = -azimuth_steps; a <= azimuth_steps; ++a) {
    for (int e = -elevation_steps; e <= elevation_steps; ++e) {
      consider({azimuth_deg + a * options_.azimuth_step,
                elevation_deg + e * options_.elevation_step, 0.0},
               options_.distance);
    }
  }

  // Nearer and farther cameras from the grid's best view: the pattern search
  // alone walks from 2.5 radii toward a near camera's 1.7 only when no angle
  // move compensates the perspective on the way.
  if (options_.fit_distance) {
    const ViewAngles grid_best = best.angles;
    for (const double factor : {0.65, 1.6, 3.2}) consider(grid_best, options_.distance * factor);
  }

  // Azimuth, elevation, in-plane angle, ln(distance).
  double steps[4] = {options_.azimuth_step / 2, options_.elevation_step / 2, options_.inplane_step,
                     options_.distance_step};
  const int axes = options_.fit_distance ? 4 : 3;
  while (steps[0] >= options_.final_step && renders_ < options_.max_renders) {
    bool moved = false;
    for (int axis = 0; axis < axes && renders_ < options_.max_renders; ++axis) {
      for (const double sign : {1.0, -1.0}) {
        ViewAngles next = best.angles;
        double log_distance = std::log(best.distance);
        double* value[4] = {&next.azimuth_deg, &next.elevation_deg, &next.inplane_deg,
                            &log_distance};
        *value[axis] += sign * steps[axis];
        if (consider(next, std::exp(log_distance))) {
          moved = true;
          break;
        }
      }
    }
    if (!moved) {
      for (double& step : steps) step /= 2;
    }
  }
  best.angles.azimuth_deg = WrapAzimuth(best.angles.azimuth_deg);
  best.renders = renders_;
  return best;
}

absl::StatusOr<std::vector<std::vector<RefinedStart>>> RefineEach(
    const std::vector<RefineTask>& tasks, const CacheReader& cache, ModelMeshes* meshes,
    const RefineOptions& options, int threads) {
  QueryMaskOptions mask_options;
  mask_options.mask_size = options.mask_size;
  std::vector<std::vector<RefinedStart>> refined(tasks.size());
  std::vector<absl::Status> errors(tasks.size());
  std::vector<std::unique_ptr<PoseRefiner>> refiners(static_cast<size_t>(threads));
  ParallelFor(static_cast<int64_t>(tasks.size()), threads, [&](int64_t index, int worker) {
    const size_t i = static_cast<size_t>(index);
    const RefineTask& task = tasks[i];
    if (task.starts.empty()) return;
    std::unique_ptr<PoseRefiner>& refiner = refiners[static_cast<size_t>(worker)];
    if (!refiner) refiner = std::make_unique<PoseRefiner>(options);
    absl::StatusOr<std::shared_ptr<const ModelMesh>> mesh =
        meshes->Get(cache.model(*cache.Find(task.cad_id)));
    if (!mesh.ok()) {
      errors[i] = absl::Status(
          mesh.status().code(),
          absl::StrCat("query ", task.query, ": refinement: ", mesh.status().message()));
      return;
    }
    absl::StatusOr<std::vector<uint8_t>> packed = NormalizeMask(*task.mask, mask_options);
    if (!packed.ok()) {
      errors[i] = QueryError(task.query, packed.status().message());
      return;
    }
    for (const auto& [azimuth, elevation] : task.starts) {
      RefinedStart start;
      start.refined = refiner->Refine(**mesh, packed->data(), azimuth, elevation, task.cut);
      for (const double turn : task.turns) {
        ViewAngles turned = start.refined.angles;
        turned.azimuth_deg += turn;
        start.turned.push_back(
            refiner->Score(**mesh, packed->data(), turned, start.refined.distance, task.cut));
      }
      refined[i].push_back(std::move(start));
    }
  });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return refined;
}

std::optional<RefinedPose> ChooseRefined(const std::vector<RefinedStart>& starts,
                                         const std::function<double(const RefinedPose&)>& fit,
                                         double margin) {
  std::optional<RefinedPose> kept;
  double kept_fit = 0;
  int renders = 0;
  for (const RefinedStart& start : starts) {
    const RefinedPose* best = &start.refined;
    double best_fit = fit(start.refined);
    renders += start.refined.renders;
    for (const RefinedPose& turned : start.turned) {
      renders += turned.renders;
      const double turned_fit = fit(turned);
      if (turned_fit > best_fit) {
        best = &turned;
        best_fit = turned_fit;
      }
    }
    if (!kept || best_fit > kept_fit + margin) {
      kept = *best;
      kept_fit = best_fit;
    }
  }
  if (kept) kept->renders = renders;
  return kept;
}

double RotationErrorDegrees(const ViewAngles& a, const ViewAngles& b) {
  const Eigen::Matrix3d ra =
      ExtrinsicsFromCamera(CameraFrame::Spec(a.azimuth_deg, a.elevation_deg, 1.0, a.inplane_deg))
          .rotation;
  const Eigen::Matrix3d rb =
      ExtrinsicsFromCamera(CameraFrame::Spec(b.azimuth_deg, b.elevation_deg, 1.0, b.inplane_deg))
          .rotation;
  // Through the quaternion: exact near 0°, where acos of the trace is not.
  return Eigen::AngleAxisd(ra.transpose() * rb).angle() * 180.0 / M_PI;
}

}  // namespace dmask
