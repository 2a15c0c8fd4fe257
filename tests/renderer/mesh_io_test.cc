#include "renderer/mesh_io.h"

#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;
using testing::WriteFile;
using testing::WriteGridPly;

// A unit cube exported by assimp in `format`, with the root node scaled by 2
// and moved by (10, 0, 0) where the format keeps node transforms.
std::string ExportCube(const TempDir& dir, const std::string& format, const std::string& extension,
                       bool transform) {
  const std::string obj = dir / "cube-source.obj";
  testing::WriteObj(testing::MakeBox({0.5f, 0.5f, 0.5f}), obj);
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(obj, 0);
  EXPECT_NE(scene, nullptr);
  aiScene* owned = importer.GetOrphanedScene();
  if (transform) {
    owned->mRootNode->mTransformation =
        aiMatrix4x4(2, 0, 0, 10, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1);
  }
  std::string path = dir / ("cube." + extension);
  Assimp::Exporter exporter;
  EXPECT_EQ(exporter.Export(owned, format, path), AI_SUCCESS)
      << format << ": " << exporter.GetErrorString();
  delete owned;
  return path;
}

TEST(MeshIoTest, ImportsEveryRequiredFormat) {
  TempDir dir;
  const MeshImportOptions options;
  const std::vector<std::pair<std::string, std::string>> formats = {
      {"obj", "obj"},    {"ply", "ply"},  {"plyb", "ply"}, {"stl", "stl"},     {"stlb", "stl"},
      {"gltf2", "gltf"}, {"glb2", "glb"}, {"fbxa", "fbx"}, {"collada", "dae"}, {"3ds", "3ds"}};
  for (const auto& [format, extension] : formats) {
    const std::string path = ExportCube(dir, format, extension, /*transform=*/false);
    auto imported = ImportMeshFile(path, options);
    ASSERT_TRUE(imported.ok()) << format << ": " << imported.status();
    EXPECT_EQ(imported->mesh.triangles.size(), 12u) << format;
    const auto [low, high] = BoundingBox(imported->mesh);
    EXPECT_NEAR((high - low).maxCoeff(), 1.0, 1e-4) << format;
  }
  // Binary FBX (assimp 5.2 cannot read its own binary FBX export).
  auto fbx = ImportMeshFile("/usr/share/assimp/models/FBX/box.fbx", options);
  ASSERT_TRUE(fbx.ok()) << fbx.status();
  EXPECT_EQ(fbx->mesh.triangles.size(), 12u);
  // OFF (assimp imports it but does not export it).
  WriteFile(dir / "tetra.off",
            "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
            "3 0 1 2\n3 0 1 3\n3 0 2 3\n3 1 2 3\n");
  auto off = ImportMeshFile(dir / "tetra.off", options);
  ASSERT_TRUE(off.ok()) << off.status();
  EXPECT_EQ(off->mesh.triangles.size(), 4u);
}

TEST(MeshIoTest, AppliesNodeTransforms) {
  TempDir dir;
  for (const auto& [format, extension] :
       std::vector<std::pair<std::string, std::string>>{{"collada", "dae"}, {"gltf2", "gltf"}}) {
    const std::string path = ExportCube(dir, format, extension, /*transform=*/true);
    auto imported = ImportMeshFile(path, MeshImportOptions());
    ASSERT_TRUE(imported.ok()) << format << ": " << imported.status();
    const auto [low, high] = BoundingBox(imported->mesh);
    const Eigen::Vector3d extent = high - low;
    const Eigen::Vector3d center = (high + low) / 2;
    // Some formats change units or axes; the scale of 2 and the shift of 10
    // (5 cube sizes) along one axis must both show.
    EXPECT_NEAR(extent.maxCoeff() / extent.minCoeff(), 1.0, 1e-3) << format;
    EXPECT_NEAR(center.cwiseAbs().maxCoeff() / extent.maxCoeff(), 5.0, 1e-3) << format;
  }
}

TEST(MeshIoTest, DropsPointsLinesAndDegenerateFacesAndCountsThem) {
  TempDir dir;
  WriteFile(dir / "mixed.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 2 2\nv 3 3 3\n"
            "f 1 2 3\n"       // kept
            "f 1 1 2\n"       // repeated corner
            "f 1 4 5\n"       // collinear
            "l 1 2\np 3\n");  // line, point
  auto imported = ImportMeshFile(dir / "mixed.obj", MeshImportOptions());
  ASSERT_TRUE(imported.ok()) << imported.status();
  EXPECT_EQ(imported->stats.triangles, 1);
  EXPECT_EQ(imported->stats.dropped_points_lines, 2);
  EXPECT_GE(imported->stats.dropped_degenerate, 1);
  EXPECT_EQ(imported->mesh.vertices.size(), 3u);  // unused vertices are gone
}

// A binary STL of `triangles`, whose first one has NaN and second Inf corners.
std::string StlWithNonFinite(int triangles) {
  std::string stl(80, '\0');
  const uint32_t count = static_cast<uint32_t>(triangles);
  stl.append(reinterpret_cast<const char*>(&count), 4);
  for (int t = 0; t < triangles; ++t) {
    float values[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
    values[3] = static_cast<float>(t);  // distinct, non-degenerate
    if (t == 0) values[4] = std::numeric_limits<float>::quiet_NaN();
    if (t == 1) values[7] = std::numeric_limits<float>::infinity();
    stl.append(reinterpret_cast<const char*>(values), sizeof(values));
    stl.append(2, '\0');
  }
  return stl;
}

TEST(MeshIoTest, DropsNonFiniteTriangles) {
  TempDir dir;
  WriteFile(dir / "nan.stl", StlWithNonFinite(4));
  auto imported = ImportMeshFile(dir / "nan.stl", MeshImportOptions());
  ASSERT_TRUE(imported.ok()) << imported.status();
  EXPECT_EQ(imported->stats.dropped_nonfinite, 2);
  EXPECT_EQ(imported->stats.triangles, 2);
}

TEST(MeshIoTest, BadFilesGiveErrorsThatNameThem) {
  TempDir dir;
  MeshImportOptions options;
  options.timeout_seconds = 3;
  auto expect_error = [](const absl::StatusOr<ImportedMesh>& result, const std::string& path,
                         const std::string& words) {
    ASSERT_FALSE(result.ok()) << path;
    const std::string message(result.status().message());
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(words), std::string::npos) << message;
  };
  expect_error(ImportMeshFile(dir / "missing.obj", options), dir / "missing.obj", "does not exist");
  WriteFile(dir / "empty.obj", "");
  expect_error(ImportMeshFile(dir / "empty.obj", options), dir / "empty.obj", "empty");
  // Root reads every file, so "unreadable" here is a folder named like a mesh.
  ::mkdir((dir / "folder.obj").c_str(), 0755);
  expect_error(ImportMeshFile(dir / "folder.obj", options), dir / "folder.obj", "not a regular");
  WriteFile(dir / "garbage.obj", std::string("v 1 2\nf 9 9 9 9\n\x01\x02\xff", 17));
  expect_error(ImportMeshFile(dir / "garbage.obj", options), dir / "garbage.obj", "");
  const std::string stl = StlWithNonFinite(100);
  WriteFile(dir / "truncated.stl", stl.substr(0, stl.size() / 2));
  expect_error(ImportMeshFile(dir / "truncated.stl", options), dir / "truncated.stl", "");
  WriteFile(dir / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1\np 2\nl 1 2\n");
  expect_error(ImportMeshFile(dir / "points.obj", options), dir / "points.obj",
               "no usable triangles");
  WriteFile(dir / "degenerate.obj", "v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\nf 1 1 1\n");
  expect_error(ImportMeshFile(dir / "degenerate.obj", options), dir / "degenerate.obj",
               "no usable triangles");
  WriteFile(dir / "nan_only.stl", [] {
    std::string all = StlWithNonFinite(2);
    return all;
  }());
  expect_error(ImportMeshFile(dir / "nan_only.stl", options), dir / "nan_only.stl", "2 non-finite");
}

TEST(MeshIoTest, AFileThatHangsTheImporterTimesOut) {
  // assimp 5.2 loops forever on a binary PLY header without end_header.
  TempDir dir;
  WriteFile(dir / "hang.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 99999\n");
  MeshImportOptions options;
  options.timeout_seconds = 1;
  auto result = ImportMeshFile(dir / "hang.ply", options);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kDeadlineExceeded) << result.status();
  EXPECT_NE(std::string(result.status().message()).find("hang.ply"), std::string::npos);
}

void KillTheImporter(const std::string&) { ::raise(SIGKILL); }

TEST(MeshIoTest, AnImporterKilledFromOutsideIsTheMachinesFailureNotTheFiles) {
  TempDir dir;
  testing::WriteObj(testing::MakeBox({1, 1, 1}), dir / "box.obj");
  MeshImportOptions options;
  // Workers of their own (another memory limit), forked with the fault.
  options.memory_limit_bytes = (uint64_t{8} << 30) + 77;
  internal::importer_fault_for_testing = KillTheImporter;
  auto killed = ImportMeshFile(dir / "box.obj", options);
  internal::importer_fault_for_testing = nullptr;
  ASSERT_FALSE(killed.ok());
  EXPECT_EQ(killed.status().code(), absl::StatusCode::kUnavailable) << killed.status();
  EXPECT_TRUE(IsImporterLoss(killed.status()));
  EXPECT_NE(std::string(killed.status().message()).find("box.obj"), std::string::npos);
  // A bad file is the file's doing.
  WriteFile(dir / "points.obj", "v 0 0 0\nv 1 0 0\np 1\n");
  EXPECT_FALSE(IsImporterLoss(ImportMeshFile(dir / "points.obj", MeshImportOptions()).status()));
}

TEST(MeshIoTest, AnImportOverTheMemoryLimitFailsCleanly) {
  TempDir dir;
  WriteGridPly(dir / "grid.ply", 1000);  // 2M triangles
  MeshImportOptions options;
  options.memory_limit_bytes = 64 << 20;
  auto result = ImportMeshFile(dir / "grid.ply", options);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(std::string(result.status().message()).find("grid.ply"), std::string::npos)
      << result.status();
}

TEST(MeshIoTest, BrokenAssimpTestModelsFailCleanly) {
  // assimp-testmodels ships files that are broken on purpose.
  const std::string root = "/usr/share/assimp/models/invalid";
  std::string listing;
  ASSERT_EQ(testing::RunCommand("ls " + root, &listing), 0) << "assimp-testmodels missing";
  std::istringstream names(listing);
  std::string name;
  int tried = 0;
  MeshImportOptions options;
  options.timeout_seconds = 10;
  while (std::getline(names, name)) {
    auto imported = ImportMeshFile(absl::StrCat(root, "/", name), options);
    if (!imported.ok()) {
      EXPECT_NE(std::string(imported.status().message()).find(name), std::string::npos);
    }
    ++tried;
  }
  EXPECT_GT(tried, 5);
}

TEST(MeshIoTest, FiveMillionTrianglesAreRefusedOverTheLimitAndLoadUnderIt) {
  TempDir dir;
  const int n = 1582;  // 2 * 1582^2 = 5,005,448 triangles
  WriteGridPly(dir / "big.ply", n);
  MeshImportOptions limited;
  limited.max_triangles = 1'000'000;
  auto refused = ImportMeshFile(dir / "big.ply", limited);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(std::string(refused.status().message()).find("1000000 triangles"), std::string::npos);
  auto loaded = ImportMeshFile(dir / "big.ply", MeshImportOptions());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->stats.triangles, 2 * n * n);
}

TEST(MeshIoTest, ImportsFromMemory) {
  auto imported =
      ImportMeshFromMemory("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "obj", MeshImportOptions());
  ASSERT_TRUE(imported.ok()) << imported.status();
  EXPECT_EQ(imported->stats.triangles, 1);
  EXPECT_FALSE(ImportMeshFromMemory("", "obj", MeshImportOptions()).ok());
}

TEST(MeshIoTest, AppearanceBringsTexcoordsMaterialsAndTextureBytes) {
  TempDir dir;
  WriteFile(dir / "model.obj",
            "mtllib model.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
            "vt 1 1\nusemtl red\nf 1/1 2/2 3/3\nusemtl wood\nf 2/2 4/4 3/3\n");
  WriteFile(dir / "model.mtl",
            "newmtl red\nKd 0.9 0.1 0.1\nnewmtl wood\nKd 1 1 1\nmap_Kd C:\\textures\\wood.png\n");
  WriteFile(dir / "wood.png", "not really a png");
  MeshImportOptions options;
  options.appearance = true;
  auto imported = ImportMeshFile(dir / "model.obj", options);
  ASSERT_TRUE(imported.ok()) << imported.status();
  const TriangleMesh& mesh = imported->mesh;
  ASSERT_EQ(mesh.triangles.size(), 2u);
  ASSERT_EQ(mesh.texcoords.size(), mesh.vertices.size());
  ASSERT_EQ(mesh.triangle_materials.size(), 2u);
  const SurfaceMaterial& first = imported->materials.at(mesh.triangle_materials[0]);
  const SurfaceMaterial& second = imported->materials.at(mesh.triangle_materials[1]);
  EXPECT_NEAR(first.diffuse.x(), 0.9f, 1e-6);
  EXPECT_TRUE(first.texture_name.empty());
  // A Windows path in the MTL still finds the file beside the model.
  EXPECT_EQ(second.texture_bytes, "not really a png");
  // A vertex at (1, 1) carries texture coordinate (1, 1).
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (mesh.vertices[v].x() == 1 && mesh.vertices[v].y() == 1) {
      EXPECT_EQ(mesh.texcoords[v], Eigen::Vector2f(1, 1));
    }
  }
  // Without appearance, nothing of it is carried.
  auto plain = ImportMeshFile(dir / "model.obj", MeshImportOptions());
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_TRUE(plain->mesh.texcoords.empty());
  EXPECT_TRUE(plain->materials.empty());
}

}  // namespace
}  // namespace dmask
