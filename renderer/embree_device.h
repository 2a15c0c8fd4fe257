#pragma once

// The process's one Embree device, shared by every renderer, and the last
// Embree error seen on this thread (errors arrive through a callback).

#include <embree3/rtcore.h>

#include <string>

#include "absl/status/status.h"
#include "renderer/mesh.h"

namespace dmask {
namespace internal {

RTCDevice EmbreeDevice();  // nullptr when Embree cannot start
std::string& LastEmbreeError();

// Copies `mesh` into a new triangle geometry attached to `scene` as
// `geometry_id`.
absl::Status AttachTriangleMesh(RTCScene scene, const TriangleMesh& mesh, unsigned geometry_id);
// Commits `scene`; an Embree error (out of memory, say) is returned.
absl::Status CommitScene(RTCScene scene);

}  // namespace internal
}  // namespace dmask
