#pragma once

// Generated meshes with known silhouettes, and temporary folders, for tests.

#include <Eigen/Core>
#include <string>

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

void WriteObj(const TriangleMesh& mesh, const std::string& path);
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

}  // namespace dmask::testing
