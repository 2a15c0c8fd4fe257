#include "tests/support/test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <stdexcept>

#include "gtest/gtest.h"
#include "renderer/mask.h"
#include "util/file.h"

namespace dmask::testing {

void Append(const TriangleMesh& other, TriangleMesh* mesh) {
  const auto base = static_cast<uint32_t>(mesh->vertices.size());
  mesh->vertices.insert(mesh->vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const auto& triangle : other.triangles) {
    mesh->triangles.push_back({triangle[0] + base, triangle[1] + base, triangle[2] + base});
  }
}

TriangleMesh MakeBox(const Eigen::Vector3f& half_extent, const Eigen::Vector3f& center) {
  TriangleMesh mesh;
  for (int corner = 0; corner < 8; ++corner) {
    mesh.vertices.emplace_back(center.x() + ((corner & 1) ? half_extent.x() : -half_extent.x()),
                               center.y() + ((corner & 2) ? half_extent.y() : -half_extent.y()),
                               center.z() + ((corner & 4) ? half_extent.z() : -half_extent.z()));
  }
  const uint32_t faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& face : faces) {
    mesh.triangles.push_back({face[0], face[1], face[2]});
    mesh.triangles.push_back({face[0], face[2], face[3]});
  }
  return mesh;
}

TriangleMesh MakeIcosphere(int levels) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  TriangleMesh mesh;
  mesh.vertices = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                   {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  mesh.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& vertex : mesh.vertices) vertex.normalize();
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoints;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = midpoints.find(key);
      if (it != midpoints.end()) return it->second;
      mesh.vertices.push_back((mesh.vertices[a] + mesh.vertices[b]).normalized());
      const auto index = static_cast<uint32_t>(mesh.vertices.size() - 1);
      midpoints[key] = index;
      return index;
    };
    std::vector<std::array<uint32_t, 3>> next;
    for (const auto& tri : mesh.triangles) {
      const uint32_t ab = midpoint(tri[0], tri[1]);
      const uint32_t bc = midpoint(tri[1], tri[2]);
      const uint32_t ca = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], ab, ca});
      next.push_back({tri[1], bc, ab});
      next.push_back({tri[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    mesh.triangles = std::move(next);
  }
  return mesh;
}

TriangleMesh MakeSymmetricChair() {
  TriangleMesh chair;
  Append(MakeBox({0.25f, 0.03f, 0.25f}, {0, 0.45f, 0}), &chair);      // seat
  Append(MakeBox({0.25f, 0.30f, 0.03f}, {0, 0.78f, 0.22f}), &chair);  // back, behind (+z)
  for (const float x : {-0.21f, 0.21f}) {
    for (const float z : {-0.21f, 0.21f}) {
      Append(MakeBox({0.025f, 0.21f, 0.025f}, {x, 0.21f, z}), &chair);  // legs
    }
  }
  Append(MakeBox({0.03f, 0.08f, 0.20f}, {-0.22f, 0.56f, 0.0f}), &chair);  // armrests
  Append(MakeBox({0.03f, 0.08f, 0.20f}, {0.22f, 0.56f, 0.0f}), &chair);
  return chair;
}

std::vector<uint8_t> Pack(const cv::Mat1b& image) {
  std::vector<uint8_t> packed(PackedMaskBytes(image.rows));
  PackMask(image, packed.data());
  return packed;
}

void WriteGridPly(const std::string& path, int n) {
  std::ofstream out(path, std::ios::binary);
  const int vertices = (n + 1) * (n + 1);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << vertices
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << 2 * n * n
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int y = 0; y <= n; ++y) {
    for (int x = 0; x <= n; ++x) {
      const float p[3] = {static_cast<float>(x) / n, static_cast<float>(y) / n,
                          0.1f * std::sin(x * 0.01f)};
      out.write(reinterpret_cast<const char*>(p), sizeof(p));
    }
  }
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const int a = y * (n + 1) + x, b = a + 1, c = a + n + 1, d = c + 1;
      const int faces[2][3] = {{a, b, d}, {a, d, c}};
      for (const auto& face : faces) {
        const uint8_t three = 3;
        out.write(reinterpret_cast<const char*>(&three), 1);
        out.write(reinterpret_cast<const char*>(face), sizeof(face));
      }
    }
  }
}

void WriteObj(const TriangleMesh& mesh, const std::string& path) {
  std::ofstream out(path);
  for (const auto& v : mesh.vertices) out << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (const auto& t : mesh.triangles) {
    out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  }
}

void WriteFile(const std::string& path, const std::string& contents) {
  std::ofstream out(path, std::ios::binary);
  out << contents;
}

TempDir::TempDir() {
  const char* base = std::getenv("TMPDIR");
  std::string pattern = std::string(base != nullptr ? base : "/tmp") + "/dmask-test-XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = pattern;
}

TempDir::~TempDir() {
  std::string output;
  RunCommand("rm -rf '" + path_ + "'", &output);
}

std::string DmaskBinary() {
  const char* binary = std::getenv("DMASK_BINARY");
  return binary != nullptr ? binary : "build/cli/dmask";
}

int RunCommand(const std::string& command, std::string* output) {
  output->clear();
  std::FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return -1;
  std::array<char, 4096> buffer;
  size_t got = 0;
  while ((got = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) {
    output->append(buffer.data(), got);
  }
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string SharedPix3dFile(const std::string& file) {
  std::string path = "../shared/pix3d/" + file;
  if (std::ifstream(path)) return path;
  const char* required = std::getenv("DMASK_REQUIRE_SHARED_DATA");
  if (required != nullptr && std::string(required) == "1") {
    ADD_FAILURE() << path << " not found, and DMASK_REQUIRE_SHARED_DATA=1 asks for it";
  }
  return "";
}

uint64_t TrainingSeed() {
  const char* seed = std::getenv("DMASK_TEST_SEED");
  if (seed == nullptr || *seed == '\0') return 1;
  char* end = nullptr;
  const unsigned long long value = std::strtoull(seed, &end, 10);
  if (*end != '\0' || value == 0) {
    ADD_FAILURE() << "DMASK_TEST_SEED='" << seed << "' is not a positive integer";
    return 1;
  }
  return value;
}

void RecordFigure(const std::string& name, double value) {
  ::testing::Test::RecordProperty(name, std::to_string(value));
}

// A library of generated furniture: chairs, a table, a sofa, in category
// folders (a folder library).
std::string WriteFurnitureLibrary(const std::string& root) {
  for (const char* folder : {"chair", "table", "sofa"}) {
    EXPECT_TRUE(MakeDirectories(root + "/" + folder).ok());
  }
  WriteObj(MakeSymmetricChair(), root + "/chair/chair_a.obj");
  TriangleMesh wide_chair = MakeSymmetricChair();
  for (Eigen::Vector3f& v : wide_chair.vertices) v.x() *= 1.6f;
  WriteObj(wide_chair, root + "/chair/chair_b.obj");
  TriangleMesh table = MakeBox({0.8f, 0.05f, 0.5f}, {0, 0.7f, 0});
  for (const float x : {-0.7f, 0.7f}) {
    for (const float z : {-0.4f, 0.4f}) {
      Append(MakeBox({0.05f, 0.35f, 0.05f}, {x, 0.35f, z}), &table);
    }
  }
  WriteObj(table, root + "/table/table.obj");
  TriangleMesh sofa = MakeBox({1.0f, 0.25f, 0.45f}, {0, 0.25f, 0});
  Append(MakeBox({1.0f, 0.35f, 0.1f}, {0, 0.6f, 0.35f}), &sofa);
  WriteObj(sofa, root + "/sofa/sofa.obj");
  return root;
}

}  // namespace dmask::testing
