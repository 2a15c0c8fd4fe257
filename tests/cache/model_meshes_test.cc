#include "cache/model_meshes.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "renderer/library.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

// A mesh file and the cache record that names it, as precompute writes it.
struct Fixture {
  testing::TempDir dir;
  std::string path = dir / "chair.obj";
  CachedModel record;

  Fixture() {
    testing::WriteObj(testing::MakeSymmetricChair(), path);
    auto library = Library::Open(path, LibraryOptions());
    EXPECT_TRUE(library.ok()) << library.status();
    record.id = (*library)->models()[0].id;
    record.source_path = path;
    record.source_hash = *(*library)->SourceHash((*library)->models()[0]);
  }
};

TEST(ModelMeshesTest, FindsTheSourceAndRefusesAChangedOrMissingOne) {
  Fixture fixture;
  ModelMeshes meshes(1);
  const auto first = meshes.Get(fixture.record);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE((*first)->mesh.triangles.empty());
  const auto again = meshes.Get(fixture.record);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(first->get(), again->get());  // kept

  CachedModel other = fixture.record;
  other.id = "changed";
  std::ofstream(fixture.path, std::ios::app) << "v 2 2 2\n";
  const auto changed = meshes.Get(other);
  EXPECT_EQ(changed.status().code(), absl::StatusCode::kFailedPrecondition) << changed.status();
  EXPECT_NE(changed.status().message().find(fixture.path), std::string::npos);

  other.id = "gone";
  other.source_path = fixture.dir / "missing.obj";
  EXPECT_EQ(meshes.Get(other).status().code(), absl::StatusCode::kNotFound);
  other.source_path = fixture.dir / "missing.sh3f:entry/model.obj";
  EXPECT_EQ(meshes.Get(other).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace dmask
