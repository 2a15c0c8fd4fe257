#pragma once

#include <string>
#include <string_view>

namespace dmask {

bool IsValidUtf8(std::string_view text);

// Latin-1 bytes (Java .properties files) to UTF-8.
std::string Latin1ToUtf8(std::string_view text);

}  // namespace dmask
