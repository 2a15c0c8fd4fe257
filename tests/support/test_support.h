#pragma once

// Generated meshes with known silhouettes, temporary folders, the real data
// beside the repository, and the seed of the tests that train, for tests.

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "renderer/mesh.h"

namespace dmask::testing {

// An axis-aligned box centred at `center`.
TriangleMesh MakeBox(const Eigen::Vector3f& half_extent,
                     const Eigen::Vector3f& center = Eigen::Vector3f::Zero());
// A unit sphere: an icosahedron subdivided `levels` times, projected out.
TriangleMesh MakeIcosphere(int levels);
// A chair mirror-symmetric in x (seat, back at +z, four legs), front toward -z.
TriangleMesh MakeSymmetricChair();
// Appends `other` to `mesh`.
void Append(const TriangleMesh& other, TriangleMesh* mesh);

// A square image (nonzero = set) packed as renderer/mask.h has it.
std::vector<uint8_t> Pack(const cv::Mat1b& image);

void WriteObj(const TriangleMesh& mesh, const std::string& path);
// A binary PLY of an n x n grid of quads, each two triangles (2n^2), on a
// gentle wave: large meshes for the import limits, quick to write.
void WriteGridPly(const std::string& path, int n);
// A folder library of generated furniture under `root` (chairs, a table, a
// sofa, in category folders); returns `root`.
std::string WriteFurnitureLibrary(const std::string& root);
void WriteFile(const std::string& path, const std::string& contents);

// A fresh folder under $TMPDIR, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// The dmask binary under test (from $DMASK_BINARY, set by ctest).
std::string DmaskBinary();
// Runs a shell command; returns its exit status and fills `output` with
// stdout and stderr together.
int RunCommand(const std::string& command, std::string* output);

// The real Pix3D material of ../shared/pix3d (beside the repository; tests run
// in its root). Returns the path of `file` there, or "" where it is absent; the
// caller then skips with kNoSharedPix3d, the reason scripts/run_tests.sh counts
// in its summary. Where $DMASK_REQUIRE_SHARED_DATA is 1 (.ci/run sets it), an
// absent file is also a test failure, so CI cannot skip these tests unseen.
std::string SharedPix3dFile(const std::string& file);
inline constexpr char kNoSharedPix3d[] = "../shared/pix3d not found";

// The seed of the tests that train a network: 1, or $DMASK_TEST_SEED.
// bench/run_test_conditions.sh reruns those tests over many seeds to show that
// their assertions hold with a margin, not by the luck of one trajectory
// (another BLAS or CPU rounds differently and takes another one).
uint64_t TrainingSeed();
// Records a figure a test asserts on (a learned accuracy, a loss) in the
// test's JSON report (--gtest_output=json), where that sweep reads it.
void RecordFigure(const std::string& name, double value);

}  // namespace dmask::testing
