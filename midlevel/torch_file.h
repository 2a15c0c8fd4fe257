#pragma once

// Saving and loading libtorch archives (modules, optimizers) as dmask does
// everywhere: a save goes through PATH.partial renamed over PATH, so a reader
// never sees half a file; a load turns libtorch's exceptions into a Status
// naming the file and what it should hold.

#include <torch/serialize.h>

#include <cstdio>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace dmask {

template <typename Saved>
absl::Status SaveTorchAtomically(const Saved& saved, const std::string& path) {
  const std::string temporary = path + ".partial";
  try {
    torch::save(saved, temporary);
  } catch (const c10::Error& error) {
    return absl::InternalError(
        absl::StrCat("cannot write '", path, "': ", error.what_without_backtrace()));
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("cannot write '", path, "'"));
  }
  return absl::OkStatus();
}

// `what` names the contents in the error ("the encoder").
template <typename Loaded>
absl::Status LoadTorch(Loaded& loaded, const std::string& path, const std::string& what) {
  try {
    torch::load(loaded, path);
  } catch (const c10::Error& error) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot load ", what, " '", path, "': ", error.what_without_backtrace()));
  }
  return absl::OkStatus();
}

}  // namespace dmask
