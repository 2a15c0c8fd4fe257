#include "synth/scene_parts.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "codec/image_io.h"
#include "renderer/category_map.h"
#include "synth/synth.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/status.h"
#include "util/strings.h"

namespace dmask {
namespace internal {
namespace {

// Decoded once per model; textures over 512 pixels a side are shrunk.
std::shared_ptr<const cv::Mat3f> DecodeTexture(const std::string& bytes) {
  if (bytes.empty()) return nullptr;
  absl::StatusOr<cv::Mat> read = DecodeImageBytes(bytes, cv::IMREAD_COLOR);
  if (!read.ok()) return nullptr;
  cv::Mat decoded = *std::move(read);
  const int side = std::max(decoded.cols, decoded.rows);
  if (side > 512) {
    const double scale = 512.0 / side;
    cv::resize(decoded, decoded, cv::Size(), scale, scale, cv::INTER_AREA);
  }
  auto texture = std::make_shared<cv::Mat3f>(decoded.rows, decoded.cols);
  for (int r = 0; r < decoded.rows; ++r) {
    for (int c = 0; c < decoded.cols; ++c) {
      const cv::Vec3b bgr = decoded.at<cv::Vec3b>(r, c);
      (*texture)(r, c) = cv::Vec3f(SrgbToLinear(bgr[2] / 255.0f), SrgbToLinear(bgr[1] / 255.0f),
                                   SrgbToLinear(bgr[0] / 255.0f));
    }
  }
  return texture;
}

cv::Mat3b ToSrgbBgr(const cv::Mat3f& linear, double exposure) {
  cv::Mat3b out(linear.size());
  for (int r = 0; r < linear.rows; ++r) {
    for (int c = 0; c < linear.cols; ++c) {
      const cv::Vec3f& p = linear(r, c);
      for (int k = 0; k < 3; ++k) {
        out(r, c)[2 - k] = cv::saturate_cast<uint8_t>(
            255.0f * LinearToSrgb(static_cast<float>(p[k] * exposure)) + 0.5f);
      }
    }
  }
  return out;
}

double Percentile95Luminance(const cv::Mat3f& linear) {
  std::vector<float> luminance;
  luminance.reserve(linear.total());
  for (const cv::Vec3f& p : cv::Mat_<cv::Vec3f>(linear)) {
    luminance.push_back(0.2126f * p[0] + 0.7152f * p[1] + 0.0722f * p[2]);
  }
  const size_t k = luminance.size() * 95 / 100;
  std::nth_element(luminance.begin(), luminance.begin() + static_cast<std::ptrdiff_t>(k),
                   luminance.end());
  return std::max(1e-4f, luminance[k]);
}

}  // namespace

absl::Status OpenEligibleModels(const std::vector<std::string>& paths,
                                const LibraryOptions& options,
                                std::vector<std::unique_ptr<Library>>* libraries,
                                std::vector<EligibleModel>* models) {
  LibraryOptions library_options = options;
  library_options.import.appearance = true;
  std::set<std::string> folders;
  for (const std::string& path : paths) {
    DMASK_ASSIGN_OR_RETURN(std::unique_ptr<Library> library, Library::Open(path, library_options));
    for (const ModelSource& source : library->models()) {
      if (!IsPix3dCategory(source.category)) continue;
      EligibleModel model;
      model.library = library.get();
      model.source = source;
      std::string folder = FolderNameFor(source.id);
      for (int k = 2; !folders.insert(source.category + "/" + folder).second; ++k) {
        folder = absl::StrCat(FolderNameFor(source.id), "_", k);
      }
      model.dataset_path = absl::StrCat("model/", source.category, "/", folder, "/model.obj");
      models->push_back(std::move(model));
    }
    libraries->push_back(std::move(library));
  }
  return absl::OkStatus();
}

std::vector<std::shared_ptr<const cv::Mat3f>> RoomTextures(size_t model_count, AssetCache* assets) {
  std::vector<std::shared_ptr<const cv::Mat3f>> textures;
  for (size_t m = 0; m < model_count; ++m) {
    absl::StatusOr<const ModelAsset*> asset = assets->Get(m);
    if (!asset.ok()) continue;
    for (const auto& texture : (*asset)->textures) textures.push_back(texture);
  }
  return textures;
}

absl::StatusOr<WallPhoto> LoadWallPhoto(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(path));
  WallPhoto photo;
  photo.texture = DecodeTexture(bytes);
  if (photo.texture == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("wall photograph '", path, "' is not a JPEG or PNG image"));
  }
  Hasher128 hasher;
  hasher.Update(bytes);
  photo.hash = hasher.Finish().ToHex();
  return photo;
}

absl::StatusOr<std::unique_ptr<ModelAsset>> LoadAsset(const EligibleModel& model) {
  DMASK_ASSIGN_OR_RETURN(LoadedModel loaded, model.library->Load(model.source));
  auto asset = std::make_unique<ModelAsset>();
  asset->mesh = std::move(loaded.mesh);
  // Catalog models are stretched to their size in centimetres before the
  // normalization, so its scale gives their real size.
  if (model.source.source_path.find(".sh3f:") != std::string::npos) {
    asset->radius_cm = 1.0 / loaded.normalization.scale;
  }
  for (const SurfaceMaterial& material : loaded.materials) {
    SceneMaterial scene_material;
    std::shared_ptr<const cv::Mat3f> texture = DecodeTexture(material.texture_bytes);
    const bool dark = material.diffuse.sum() < 0.05f;
    // Kd is linear (as Blender and SweetHome3D write it); a texture
    // multiplies it, unless Kd is black (exporters that leave it out).
    scene_material.albedo = texture != nullptr && dark ? Eigen::Vector3f::Ones() : material.diffuse;
    if (material.opacity < 0.5f) {  // glass: a pale, bluish surface
      scene_material.albedo = 0.5f * scene_material.albedo + Eigen::Vector3f(0.35f, 0.4f, 0.45f);
    }
    scene_material.texture = texture;
    if (texture != nullptr) asset->textures.push_back(texture);
    asset->materials.push_back(std::move(scene_material));
  }
  asset->box_min = Eigen::Vector3d::Constant(1e9);
  asset->box_max = Eigen::Vector3d::Constant(-1e9);
  asset->footprint_radius = 0;
  for (const Eigen::Vector3f& vertex : asset->mesh.vertices) {
    asset->box_min = asset->box_min.cwiseMin(vertex.cast<double>());
    asset->box_max = asset->box_max.cwiseMax(vertex.cast<double>());
    asset->footprint_radius =
        std::max<double>(asset->footprint_radius, std::hypot(vertex.x(), vertex.z()));
  }
  DMASK_ASSIGN_OR_RETURN(asset->caster, RayCaster::Create(asset->mesh));
  return asset;
}

absl::StatusOr<const ModelAsset*> AssetCache::Get(size_t index) {
  Slot* slot;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    slot = &slots_[index];
  }
  std::call_once(slot->once, [&] {
    auto loaded = LoadAsset((*models_)[index]);
    if (loaded.ok()) {
      slot->asset = *std::move(loaded);
    } else {
      slot->status = loaded.status();
    }
  });
  if (!slot->status.ok()) return slot->status;
  return slot->asset.get();
}

uint64_t Mix(uint64_t seed, uint64_t value) {
  uint64_t x = seed ^ (value + 0x9E3779B97F4A7C15ull + (seed << 6) + (seed >> 2));
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

double Uniform(std::mt19937_64* random, double low, double high) {
  return std::uniform_real_distribution<double>(low, high)(*random);
}

bool Chance(std::mt19937_64* random, double probability) {
  return Uniform(random, 0, 1) < probability;
}

void AddQuad(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
             const Eigen::Vector3f& d, float tile, TriangleMesh* mesh) {
  const auto base = static_cast<uint32_t>(mesh->vertices.size());
  const float width = (b - a).norm() / tile, height = (d - a).norm() / tile;
  for (const auto& [vertex, uv] :
       {std::pair{a, Eigen::Vector2f(0, 0)}, std::pair{b, Eigen::Vector2f(width, 0)},
        std::pair{c, Eigen::Vector2f(width, height)}, std::pair{d, Eigen::Vector2f(0, height)}}) {
    mesh->vertices.push_back(vertex);
    mesh->texcoords.push_back(uv);
  }
  mesh->triangles.push_back({base, base + 1, base + 2});
  mesh->triangles.push_back({base, base + 2, base + 3});
}

Eigen::Vector3f RandomColour(std::mt19937_64* random, double lightness_low, double lightness_high,
                             double saturation) {
  const double lightness = Uniform(random, lightness_low, lightness_high);
  Eigen::Vector3f colour;
  for (int c = 0; c < 3; ++c) {
    colour[c] = static_cast<float>(
        std::clamp(lightness * (1 + saturation * Uniform(random, -1, 1)), 0.0, 1.0));
  }
  for (int c = 0; c < 3; ++c) colour[c] = SrgbToLinear(colour[c]);
  return colour;
}

SceneMesh RoomSurface(bool textured, double lightness_low, double lightness_high,
                      const std::vector<std::shared_ptr<const cv::Mat3f>>& textures, uint8_t label,
                      std::mt19937_64* random) {
  SceneMesh mesh;
  mesh.label = label;
  SceneMaterial material;
  material.albedo = RandomColour(random, lightness_low, lightness_high, 0.15);
  if (textured && !textures.empty()) {
    material.texture =
        textures[std::uniform_int_distribution<size_t>(0, textures.size() - 1)(*random)];
    material.albedo = Eigen::Vector3f::Constant(static_cast<float>(Uniform(random, 0.7, 1.0)));
  }
  mesh.materials.push_back(material);
  return mesh;
}

Eigen::Vector3f LightColour(int count, std::mt19937_64* random) {
  const double warmth = Uniform(random, 0, 1);
  const Eigen::Vector3f warm(1.0f, 0.82f, 0.62f), cool(0.78f, 0.88f, 1.0f);
  return static_cast<float>(Uniform(random, 0.6, 1.2) / count) *
         (static_cast<float>(warmth) * warm + static_cast<float>(1 - warmth) * cool);
}

cv::Mat3b Photograph(const cv::Mat3f& colour, const SynthDomain& domain, std::mt19937_64* random,
                     int* quality) {
  // Camera effects, then the photograph.
  const double exposure =
      Uniform(random, domain.exposure_low, domain.exposure_high) / Percentile95Luminance(colour);
  cv::Mat3b photo = ToSrgbBgr(colour, exposure);
  if (Chance(random, domain.blur)) {
    cv::GaussianBlur(photo, photo, cv::Size(0, 0), Uniform(random, 0.4, 1.2));
  }
  const double noise_sigma = Uniform(random, 0, domain.noise_max) * 255;
  if (noise_sigma > 0.01) {
    cv::Mat noise(photo.size(), CV_32FC3);
    cv::RNG noise_random(static_cast<uint64_t>((*random)()));
    noise_random.fill(noise, cv::RNG::NORMAL, 0, noise_sigma);
    cv::Mat noisy;
    photo.convertTo(noisy, CV_32FC3);
    noisy += noise;
    noisy.convertTo(photo, CV_8UC3);
  }
  *quality = std::uniform_int_distribution<int>(domain.jpeg_quality_low,
                                                domain.jpeg_quality_high)(*random);
  return photo;
}

}  // namespace internal
}  // namespace dmask
