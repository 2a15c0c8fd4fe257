#include "codec/image_io.h"

#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "codec/codec_module.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kModuleFile[] = "libdmask_opencv_codecs.so";

// Where the module may be, in the order tried.
std::vector<std::string> ModuleCandidates() {
  std::vector<std::string> candidates;
  std::error_code error;
  const std::filesystem::path program = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) candidates.push_back(program.parent_path() / "../lib/dmask" / kModuleFile);
  candidates.push_back(std::filesystem::path(DMASK_CODEC_MODULE_DIR) / kModuleFile);
  return candidates;
}

struct LoadedModule {
  const CodecModule* module = nullptr;
  std::string error;  // why `module` is null
};

LoadedModule Load() {
  LoadedModule loaded;
  std::vector<std::string> tried;
  for (const std::string& path : ModuleCandidates()) {
    void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      tried.emplace_back(dlerror());
      continue;
    }
    using Entry = const CodecModule* (*)();
    auto entry = reinterpret_cast<Entry>(dlsym(handle, DMASK_CODEC_MODULE_SYMBOL));
    if (entry == nullptr) {
      tried.push_back(absl::StrCat(path, ": no symbol ", DMASK_CODEC_MODULE_SYMBOL));
      continue;
    }
    loaded.module = entry();  // the handle stays open for the life of the process
    return loaded;
  }
  loaded.error = absl::StrCat("cannot load the image codec module: ", absl::StrJoin(tried, "; "));
  return loaded;
}

absl::StatusOr<const CodecModule*> Module() {
  static const LoadedModule* const kLoaded = new LoadedModule(Load());
  if (kLoaded->module == nullptr) return absl::InternalError(kLoaded->error);
  return kLoaded->module;
}

}  // namespace

absl::StatusOr<cv::Mat> DecodeImageBytes(std::string_view encoded, int flags) {
  DMASK_ASSIGN_OR_RETURN(const CodecModule* module, Module());
  if (encoded.size() > static_cast<size_t>(INT_MAX)) {
    return absl::InvalidArgumentError(
        absl::StrCat("an encoded image of ", encoded.size(), " bytes is over the decoder's limit"));
  }
  cv::Mat image;
  std::string error;
  if (!module->decode(reinterpret_cast<const uint8_t*>(encoded.data()), encoded.size(), flags,
                      &image, &error)) {
    return absl::InvalidArgumentError(error);
  }
  return image;
}

absl::StatusOr<std::vector<uint8_t>> EncodeImageBytes(const std::string& extension,
                                                      const cv::Mat& image,
                                                      const std::vector<int>& params) {
  DMASK_ASSIGN_OR_RETURN(const CodecModule* module, Module());
  std::vector<uint8_t> encoded;
  std::string error;
  if (!module->encode(extension, image, params, &encoded, &error)) {
    return absl::InvalidArgumentError(absl::StrCat("cannot encode a ", image.cols, "x", image.rows,
                                                   " image as ", extension, ": ", error));
  }
  return encoded;
}

absl::Status WriteImage(const std::string& path, const cv::Mat& image,
                        const std::vector<int>& params) {
  const std::string extension = std::filesystem::path(path).extension().string();
  auto encoded = EncodeImageBytes(extension.empty() ? path : extension, image, params);
  if (!encoded.ok()) {
    return absl::InternalError(
        absl::StrCat("cannot write '", path, "': ", encoded.status().message()));
  }
  return WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(encoded->data()), encoded->size()));
}

absl::StatusOr<cv::Mat> ReadImage(const std::string& path, int flags) {
  DMASK_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(path, size_t{1} << 30));
  auto image = DecodeImageBytes(bytes, flags);
  if (!image.ok()) {
    return absl::Status(image.status().code(),
                        absl::StrCat("cannot decode '", path, "': ", image.status().message()));
  }
  return image;
}

}  // namespace dmask
