#pragma once

// The process's one Embree device, shared by every renderer, and the last
// Embree error seen on this thread (errors arrive through a callback).

#include <embree3/rtcore.h>

#include <string>

namespace dmask {
namespace internal {

RTCDevice EmbreeDevice();  // nullptr when Embree cannot start
std::string& LastEmbreeError();

}  // namespace internal
}  // namespace dmask
