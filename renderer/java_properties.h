#pragma once

// A reader for Java .properties text (Latin-1 with \uXXXX escapes, '#'/'!'
// comments, '=' ':' or whitespace separators, '\' line continuations), as
// SweetHome3D writes PluginFurnitureCatalog.properties. Values come out as
// UTF-8.

#include <map>
#include <string>
#include <string_view>

namespace dmask {

std::map<std::string, std::string> ParseJavaProperties(std::string_view text);

}  // namespace dmask
