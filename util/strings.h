#pragma once

#include <string>
#include <string_view>

namespace dmask {

bool IsValidUtf8(std::string_view text);

}  // namespace dmask
