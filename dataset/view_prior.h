#pragma once

// How often each view of a category is photographed: a smoothed histogram of
// azimuth and one of elevation per category, from a camera table
// (dataset/camera_table.h; `dmask dataset stats FILE --cameras-out TSV`).
// Wardrobes and bookcases are photographed from the front, beds and sofas
// from the front half, and a mask cannot tell a symmetric model's front from
// its back (pose/symmetry.h): the prior decides between such poses
// (pose/mask_pose.h) and orders the views that match a mask alike in
// retrieval (index/exact_retrieval.h RetrievalRequest::view_prior). Build it
// from annotations other than those it is judged on.
//
// Immutable once created; thread safe.

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/camera_table.h"

namespace dmask {

struct ViewPriorOptions {
  double azimuth_step = 15;    // histogram bins over [0, 360), degrees (must divide 360)
  double elevation_step = 10;  // histogram bins over [−90, 90], degrees (must divide 180)
  double pseudo_count = 1;     // added to every bin (Laplace smoothing), > 0

  absl::Status Check() const;
};

class ViewPrior {
 public:
  // No categories: every LogRatio is 0.
  ViewPrior() = default;
  static absl::StatusOr<ViewPrior> Create(const std::vector<CameraRow>& rows,
                                          const ViewPriorOptions& options = {});
  static absl::StatusOr<ViewPrior> Read(const std::string& camera_table,
                                        const ViewPriorOptions& options = {});

  bool empty() const { return categories_.empty(); }
  // ln of the category's density at this view over the uniform density
  // (azimuth and elevation independent, each over its bins): > 0 where its
  // photographs are more common than uniform. 0 for a category without rows.
  double LogRatio(const std::string& category, double azimuth_deg, double elevation_deg) const;
  // Rows per category.
  std::map<std::string, int> Counts() const;

 private:
  struct Category {
    int rows = 0;
    std::vector<double> azimuth, elevation;  // ln(bin density / uniform density)
  };
  ViewPriorOptions options_;
  std::map<std::string, Category> categories_;
};

}  // namespace dmask
