#pragma once

// The one rule for which pixels of an object mask are the object, for every
// module that reads masks (index, midlevel, the server, the client, the
// benchmarks): 8-bit grey at or above this level (16-bit masks are scaled to
// 8 bits first; colour is converted to grey).

namespace dmask {

inline constexpr int kObjectGreyLevel = 128;

}  // namespace dmask
