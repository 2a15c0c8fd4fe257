#pragma once

// Annotations with a known pose for the pose tests.

#include <nlohmann/json.hpp>
#include <string>

#include "renderer/camera.h"

namespace dmask::testing {

// A pix3d.json record of `image` seen from (azimuth, elevation) degrees at
// distance 3, with the given mask, CAD model and category.
inline nlohmann::json PoseRecord(const std::string& image, const std::string& mask,
                                 const std::string& model, const std::string& category,
                                 double azimuth, double elevation) {
  const Extrinsics extrinsics = ExtrinsicsFromCamera(CameraFrame::Spec(azimuth, elevation, 3.0));
  nlohmann::json rotation = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) {
    rotation.push_back(
        {extrinsics.rotation(r, 0), extrinsics.rotation(r, 1), extrinsics.rotation(r, 2)});
  }
  return {{"img", image},
          {"mask", mask},
          {"model", model},
          {"category", category},
          {"rot_mat", rotation},
          {"trans_mat",
           {extrinsics.translation.x(), extrinsics.translation.y(), extrinsics.translation.z()}}};
}

}  // namespace dmask::testing
