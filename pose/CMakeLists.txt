# Pose without networks: from a mask alone, render-and-compare refinement, and
# the interface of a pose model (pose/pose_model.h). No libtorch: the server
# and the light commands link this; the networks are posenet/.
dmask_add_library(dmask_pose SRCS mask_pose.cc pose_model.cc pose_query.cc refine.cc symmetry.cc
  DEPS dmask_index dmask_cache dmask_dataset dmask_renderer opencv_core absl::status
       absl::statusor absl::strings
  PRIVATE_DEPS dmask_util)
