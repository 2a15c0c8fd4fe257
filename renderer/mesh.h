#pragma once

// Triangle meshes as the renderer sees them: positions and index triples, and
// for shaded rendering (imported with appearance) texture coordinates and
// material indices. Import cleans them (see CleanMesh) and normalizes them
// into the unit bounding sphere of the geometry spec
// (shared/spec/geometry.md).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace dmask {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
  // Either empty or one per vertex / per triangle.
  std::vector<Eigen::Vector2f> texcoords;
  std::vector<uint16_t> triangle_materials;  // index into the import's materials
};

// A surface's look, as the model file states it (MTL Kd / map_Kd, ...).
struct SurfaceMaterial {
  Eigen::Vector3f diffuse = Eigen::Vector3f::Constant(0.7f);  // sRGB in [0, 1]
  float opacity = 1.0f;
  std::string texture_name;   // as the file names it; empty: none
  std::string texture_bytes;  // the encoded image (PNG, JPEG, ...); empty when not found
};

// What import kept and dropped, reported per model.
struct MeshStats {
  int64_t input_faces = 0;           // faces in the file, any kind
  int64_t dropped_points_lines = 0;  // faces with fewer than three corners
  int64_t dropped_degenerate = 0;    // zero-area triangles
  int64_t dropped_nonfinite = 0;     // triangles touching a NaN/Inf vertex
  int64_t triangles = 0;             // what is left
};

// x_normalized = (x - center) * scale.
struct Normalization {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double scale = 1.0;
};

// Drops non-finite and degenerate triangles (counting them in `stats`) and
// vertices no triangle uses. A triangle is degenerate when its area is below
// 1e-12 of its longest edge squared (repeated or collinear corners).
void CleanMesh(TriangleMesh* mesh, MeshStats* stats);

// The spec's normalization: the centre of the axis-aligned bounding box goes
// to the origin, and the farthest vertex to distance 1. `mesh` must be clean
// and non-empty.
Normalization ComputeNormalization(const TriangleMesh& mesh);
void ApplyNormalization(const Normalization& normalization, TriangleMesh* mesh);

// Axis-aligned bounding box of the vertices; (min, max).
std::pair<Eigen::Vector3d, Eigen::Vector3d> BoundingBox(const TriangleMesh& mesh);

}  // namespace dmask
