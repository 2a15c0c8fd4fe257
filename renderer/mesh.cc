#include "renderer/mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace dmask {

void CleanMesh(TriangleMesh* mesh, MeshStats* stats) {
  const size_t vertex_count = mesh->vertices.size();
  const bool has_texcoords = mesh->texcoords.size() == vertex_count && vertex_count > 0;
  const bool has_materials =
      mesh->triangle_materials.size() == mesh->triangles.size() && !mesh->triangles.empty();
  if (!has_texcoords) mesh->texcoords.clear();
  if (!has_materials) mesh->triangle_materials.clear();
  std::vector<uint8_t> finite(vertex_count);
  for (size_t v = 0; v < vertex_count; ++v) {
    finite[v] = mesh->vertices[v].allFinite() ? 1 : 0;
  }
  std::vector<uint32_t> remap(vertex_count, std::numeric_limits<uint32_t>::max());
  uint32_t used = 0;
  size_t kept = 0;
  for (size_t t = 0; t < mesh->triangles.size(); ++t) {
    const std::array<uint32_t, 3> triangle = mesh->triangles[t];
    if (!finite[triangle[0]] || !finite[triangle[1]] || !finite[triangle[2]]) {
      ++stats->dropped_nonfinite;
      continue;
    }
    const Eigen::Vector3d a = mesh->vertices[triangle[0]].cast<double>();
    const Eigen::Vector3d b = mesh->vertices[triangle[1]].cast<double>();
    const Eigen::Vector3d c = mesh->vertices[triangle[2]].cast<double>();
    const double twice_area = (b - a).cross(c - a).norm();
    const double longest_squared =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (!(twice_area > 1e-12 * longest_squared) || longest_squared == 0.0) {
      ++stats->dropped_degenerate;
      continue;
    }
    if (has_materials) mesh->triangle_materials[kept] = mesh->triangle_materials[t];
    auto& out = mesh->triangles[kept++];
    for (int k = 0; k < 3; ++k) {
      uint32_t& index = remap[triangle[k]];
      if (index == std::numeric_limits<uint32_t>::max()) index = used++;
      out[k] = index;
    }
  }
  mesh->triangles.resize(kept);
  if (has_materials) mesh->triangle_materials.resize(kept);
  std::vector<Eigen::Vector3f> vertices(used);
  std::vector<Eigen::Vector2f> texcoords(has_texcoords ? used : 0);
  for (size_t v = 0; v < vertex_count; ++v) {
    if (remap[v] != std::numeric_limits<uint32_t>::max()) {
      vertices[remap[v]] = mesh->vertices[v];
      if (has_texcoords) texcoords[remap[v]] = mesh->texcoords[v];
    }
  }
  mesh->vertices = std::move(vertices);
  mesh->texcoords = std::move(texcoords);
  stats->triangles = static_cast<int64_t>(kept);
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> BoundingBox(const TriangleMesh& mesh) {
  Eigen::Vector3d low = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d high = -low;
  for (const Eigen::Vector3f& vertex : mesh.vertices) {
    low = low.cwiseMin(vertex.cast<double>());
    high = high.cwiseMax(vertex.cast<double>());
  }
  return {low, high};
}

Normalization ComputeNormalization(const TriangleMesh& mesh) {
  const auto [low, high] = BoundingBox(mesh);
  Normalization normalization;
  normalization.center = 0.5 * (low + high);
  double radius_squared = 0.0;
  for (const Eigen::Vector3f& vertex : mesh.vertices) {
    radius_squared =
        std::max(radius_squared, (vertex.cast<double>() - normalization.center).squaredNorm());
  }
  normalization.scale = radius_squared > 0.0 ? 1.0 / std::sqrt(radius_squared) : 1.0;
  return normalization;
}

void ApplyNormalization(const Normalization& normalization, TriangleMesh* mesh) {
  for (Eigen::Vector3f& vertex : mesh->vertices) {
    vertex = ((vertex.cast<double>() - normalization.center) * normalization.scale).cast<float>();
  }
}

}  // namespace dmask
