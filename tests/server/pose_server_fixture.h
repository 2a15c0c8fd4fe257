#pragma once

// The pose server tests' folder: a bars dataset (tests/posenet/pose_test_data.h)
// with its mid-level features, both stages trained on it once (model/), the
// bars cache with its mesh (bars.dmask, bar.obj) and one without
// (no_mesh.dmask). Training is most of a test's time, so ctest builds the
// folder once, with the program pose_server_fixture (a FIXTURES_SETUP test),
// into $DMASK_POSE_SERVER_FIXTURE, and every test process reads it; a test
// run by hand, without that folder, builds its own.

#include <string>

#include "absl/status/status.h"

namespace dmask::testing {

// Builds the folder at `dir` (which must not exist yet).
absl::Status BuildPoseServerFixture(const std::string& dir);

// Where a finished folder of $DMASK_POSE_SERVER_FIXTURE is, or "" when the
// variable is unset or the folder unfinished.
std::string SharedPoseServerFixture();

// The file whose presence says a folder is finished.
inline constexpr char kPoseServerFixtureDone[] = "complete";

}  // namespace dmask::testing
