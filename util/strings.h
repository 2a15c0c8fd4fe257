#pragma once

#include <string>
#include <string_view>

namespace dmask {

bool IsValidUtf8(std::string_view text);

// `text` as one path component: letters, digits, '-' and '.' kept, anything
// else '_', at most 80 characters (a model id as a dataset's folder name).
std::string FolderNameFor(std::string_view text);

}  // namespace dmask
