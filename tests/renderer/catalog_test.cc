// SweetHome3D catalogs, the category table, and the libraries built on them.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zip.h>

#include <map>
#include <opencv2/imgproc.hpp>

#include "renderer/category_map.h"
#include "renderer/java_properties.h"
#include "renderer/library.h"
#include "renderer/raycaster.h"
#include "renderer/sh3f_catalog.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;
using testing::WriteFile;

constexpr char kScopia[] = "/usr/share/sweethome3d/furniture/Scopia.sh3f";

TEST(JavaPropertiesTest, ReadsEscapesContinuationsAndComments) {
  const auto properties = ParseJavaProperties(
      "# comment\n! also\nname#1=Caf\\u00e9 chair\nlong = a \\\n    b\nkey:value\n"
      "spaced\\ key = x\nlatin=\xe9\n");
  EXPECT_EQ(properties.at("name#1"), "Caf\xc3\xa9 chair");
  EXPECT_EQ(properties.at("long"), "a b");
  EXPECT_EQ(properties.at("key"), "value");
  EXPECT_EQ(properties.at("spaced key"), "x");
  EXPECT_EQ(properties.at("latin"), "\xc3\xa9");
  EXPECT_EQ(properties.count("# comment"), 0u);
}

TEST(CategoryMapTest, DefaultTableMapsCatalogNames) {
  const CategoryMap& map = CategoryMap::Default();
  auto category = [&map](const std::string& name, const std::string& catalog) {
    return map.Classify({name, "", catalog}).value_or("-");
  };
  EXPECT_EQ(category("Chair", "Living room"), "chair");
  EXPECT_EQ(category("Winchester armchair", "Living room"), "chair");
  EXPECT_EQ(category("Bar stool", "Living room"), "chair");
  EXPECT_EQ(category("Sofa 2 seats", "Living room"), "sofa");
  EXPECT_EQ(category("Futon couch", "Living room"), "sofa");
  EXPECT_EQ(category("Bunk bed", "Bedroom"), "bed");
  EXPECT_EQ(category("Bedside table", "Bedroom"), "table");
  EXPECT_EQ(category("Wooden desk", "Office"), "desk");
  EXPECT_EQ(category("Full bookcase", "Living room"), "bookcase");
  EXPECT_EQ(category("Wardrobe", "Bedroom"), "wardrobe");
  EXPECT_EQ(category("Table fan", "Miscellaneous"), "-");
  EXPECT_EQ(category("Desk lamp", "Lights"), "-");
  EXPECT_EQ(category("Washbasin", "Bathroom"), "-");
}

TEST(CategoryMapTest, ParseErrorsNameTheLine) {
  auto bad_category = CategoryMap::Parse("# header\ncouch\tname\tsofa\n", "map.tsv");
  ASSERT_FALSE(bad_category.ok());
  EXPECT_NE(std::string(bad_category.status().message()).find("map.tsv:2"), std::string::npos);
  EXPECT_NE(std::string(bad_category.status().message()).find("bed, bookcase"), std::string::npos);
  EXPECT_FALSE(CategoryMap::Parse("chair\tcolour\tx\n", "m").ok());
  EXPECT_FALSE(CategoryMap::Parse("chair\tname\t(\n", "m").ok());
  EXPECT_FALSE(CategoryMap::Parse("chair\tname\n", "m").ok());
}

// Writes a small catalog: a tetrahedron entry, one pointing to a missing
// model, and one that fits no category.
std::string WriteTestCatalog(const TempDir& dir) {
  std::string path = dir / "test.sh3f";
  int error = 0;
  zip_t* archive = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  EXPECT_NE(archive, nullptr);
  static const std::string kProperties =
      "id=Test\n"
      "id#1=Test#chair\nname#1=Chair\ncategory#1=Living room\nmodel#1=/chair/chair.obj\n"
      "width#1=50\nheight#1=100\ndepth#1=40\nmodelRotation#1=1 0 0 0 1 0 0 0 1\n"
      "id#2=Test#ghost\nname#2=Table\ncategory#2=Living room\nmodel#2=/ghost/ghost.obj\n"
      "width#2=50\nheight#2=50\ndepth#2=50\n"
      "id#3=Test#sink\nname#3=Washbasin\ncategory#3=Bathroom\nmodel#3=/chair/chair.obj\n"
      "width#3=50\nheight#3=50\ndepth#3=50\n"
      "id#4=Test#bad\nname#4=Chair\ncategory#4=Office\nmodel#4=/chair/chair.obj\n"
      "width#4=-3\nheight#4=50\ndepth#4=50\n";
  static const std::string kObj =
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\n"
      "f 2 3 4\nmtllib chair.mtl\n";
  static const std::string kMtl = "newmtl a\nKd 1 0 0\n";
  auto add = [archive](const char* name, const std::string& contents) {
    zip_source_t* source = zip_source_buffer(archive, contents.data(), contents.size(), 0);
    ASSERT_GE(zip_file_add(archive, name, source, ZIP_FL_OVERWRITE), 0);
  };
  add("PluginFurnitureCatalog.properties", kProperties);
  add("chair/chair.obj", kObj);
  add("chair/chair.mtl", kMtl);
  EXPECT_EQ(zip_close(archive), 0);
  return path;
}

TEST(CatalogLibraryTest, ReadsEntriesAndListsWhatItLeavesOut) {
  TempDir dir;
  auto library = Library::Open(WriteTestCatalog(dir), LibraryOptions());
  ASSERT_TRUE(library.ok()) << library.status();
  const auto& models = (*library)->models();
  ASSERT_EQ(models.size(), 2u);
  EXPECT_EQ(models[0].id, "Test#chair");
  EXPECT_EQ(models[0].category, "chair");
  EXPECT_EQ(models[1].id, "Test#ghost");
  ASSERT_EQ((*library)->left_out().size(), 2u);  // the sink and the bad size

  auto chair = (*library)->Load(models[0]);
  ASSERT_TRUE(chair.ok()) << chair.status();
  EXPECT_EQ(chair->mesh.triangles.size(), 4u);
  // Stretched to 50 x 100 x 40 and normalized: the extents keep those ratios.
  const auto [low, high] = BoundingBox(chair->mesh);
  const Eigen::Vector3d extent = high - low;
  EXPECT_NEAR(extent.y() / extent.x(), 2.0, 1e-5);
  EXPECT_NEAR(extent.z() / extent.x(), 0.8, 1e-5);

  auto ghost = (*library)->Load(models[1]);
  ASSERT_FALSE(ghost.ok());
  EXPECT_NE(std::string(ghost.status().message()).find("missing model"), std::string::npos);
  EXPECT_NE(std::string(ghost.status().message()).find("Test#ghost"), std::string::npos);
}

TEST(CatalogLibraryTest, CorruptCatalogGivesAClearError) {
  TempDir dir;
  WriteFile(dir / "broken.sh3f", "PK\x03\x04 not really a zip");
  auto library = Library::Open(dir / "broken.sh3f", LibraryOptions());
  ASSERT_FALSE(library.ok());
  EXPECT_NE(std::string(library.status().message()).find("broken.sh3f"), std::string::npos);
}

TEST(CatalogTransformTest, AppliesRotationStretchAndTurn) {
  CatalogEntry entry;
  entry.width = 2;
  entry.height = 4;
  entry.depth = 6;
  Eigen::Matrix3d rotation;
  rotation << 0, 0, 1, 0, 1, 0, -1, 0, 0;  // x <- z, z <- -x
  entry.model_rotation = rotation;
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 3}};
  ApplyCatalogTransform(entry, &mesh);
  const auto [low, high] = BoundingBox(mesh);
  EXPECT_NEAR((high - low).x(), 2, 1e-6);
  EXPECT_NEAR((high - low).y(), 4, 1e-6);
  EXPECT_NEAR((high - low).z(), 6, 1e-6);
  // The vertex at +z in the file goes to +x by the rotation, then to -x by
  // the 180-degree turn.
  EXPECT_LT(mesh.vertices[3].x(), mesh.vertices[0].x());
}

// Mean depth of the silhouette's top rows minus the mean over all of it.
double TopMinusMeanDepth(const RenderedImages& images) {
  const cv::Rect box = cv::boundingRect(images.silhouette);
  const cv::Mat1b top_mask = images.silhouette(cv::Rect(box.x, box.y, box.width, box.height / 5));
  const double top =
      cv::mean(images.depth(cv::Rect(box.x, box.y, box.width, box.height / 5)), top_mask)[0];
  return top - cv::mean(images.depth, images.silhouette)[0];
}

TEST(CatalogLibraryTest, KidsDeskChairFacesTheCameraAtAzimuthZero) {
  ASSERT_EQ(::access(kScopia, R_OK), 0) << "sweethome3d-furniture is not installed";
  auto library = Library::Open(kScopia, LibraryOptions());
  ASSERT_TRUE(library.ok()) << library.status();
  const ModelSource* chair = nullptr;
  for (const auto& model : (*library)->models()) {
    if (model.id == "Scopia#kids_desk_chair") chair = &model;
  }
  ASSERT_NE(chair, nullptr);
  EXPECT_EQ(chair->category, "chair");
  auto loaded = (*library)->Load(*chair);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  auto caster = RayCaster::Create(loaded->mesh);
  ASSERT_TRUE(caster.ok());
  const Intrinsics intrinsics = Intrinsics::FromVerticalFov(50, 256, 256);
  // From the front, the top of the backrest is farther than the chair on
  // average (the seat comes toward the camera); from the back, nearer.
  auto front = (*caster)->Render(CameraFrame::Spec(0, 10, 2.5), intrinsics, true);
  auto back = (*caster)->Render(CameraFrame::Spec(180, 10, 2.5), intrinsics, true);
  ASSERT_TRUE(front.ok() && back.ok());
  EXPECT_GT(TopMinusMeanDepth(*front), 0.05);
  EXPECT_LT(TopMinusMeanDepth(*back), -0.05);
}

TEST(FileLibraryTest, FoldersGiveCategoriesFollowLinksAndSkipNonUtf8Names) {
  TempDir dir;
  const std::string root = dir / "lib";
  ::mkdir(root.c_str(), 0755);
  ::mkdir((root + "/chair").c_str(), 0755);
  ::mkdir((root + "/table").c_str(), 0755);
  testing::WriteObj(testing::MakeBox({1, 1, 1}), root + "/chair/a.obj");
  testing::WriteObj(testing::MakeBox({1, 2, 1}), dir / "outside.obj");
  ASSERT_EQ(::symlink((dir / "outside.obj").c_str(), (root + "/table/linked.obj").c_str()), 0);
  ::mkdir((dir / "more").c_str(), 0755);
  testing::WriteObj(testing::MakeBox({1, 1, 3}), dir / "more/b.obj");
  ASSERT_EQ(::symlink((dir / "more").c_str(), (root + "/sofa").c_str()), 0);
  testing::WriteObj(testing::MakeBox({1, 1, 1}), root + "/chair/caf\xff.obj");
  WriteFile(root + "/chair/notes.txt", "not a mesh");

  auto library = Library::Open(root, LibraryOptions());
  ASSERT_TRUE(library.ok()) << library.status();
  std::vector<std::string> ids;
  for (const auto& model : (*library)->models()) ids.push_back(model.id + "=" + model.category);
  EXPECT_EQ(ids, (std::vector<std::string>{"chair/a.obj=chair", "sofa/b.obj=sofa",
                                           "table/linked.obj=table"}));
  ASSERT_EQ((*library)->left_out().size(), 1u);
  EXPECT_NE((*library)->left_out()[0].reason.find("UTF-8"), std::string::npos);
}

TEST(FileLibraryTest, Pix3dLayoutReadsEveryModelFileTheAnnotationsNameAndListsTheRest) {
  TempDir dir;
  const std::string instance = dir / "model/chair/IKEA_TEST";
  // A swivel chair stored per photograph, as Pix3D keeps IKEA_MARKUS.
  const std::string swivel = dir / "model/chair/IKEA_SWIVEL";
  std::string output;
  ASSERT_EQ(
      testing::RunCommand("mkdir -p '" + instance + "/textures' '" + swivel + "' '" +
                              (dir / "model/bed/IKEA_EMPTY") + "' '" + (dir / "img/chair") + "'",
                          &output),
      0);
  testing::WriteObj(testing::MakeBox({1, 1, 1}), instance + "/model.obj");
  testing::WriteObj(testing::MakeBox({1, 1, 1}), instance + "/other.obj");
  testing::WriteFile(instance + "/model.mtl", "newmtl wood\n");
  testing::WriteFile(instance + "/textures/wood.jpg", "not read here");
  testing::WriteFile(instance + "/voxel.mat", "");
  testing::WriteFile(instance + "/3d_keypoints.txt", "");
  testing::WriteObj(testing::MakeBox({1, 1, 1}), swivel + "/model_-0.36_0.02.obj");
  testing::WriteObj(testing::MakeBox({1, 1, 2}), swivel + "/model_0.45_0.07.obj");
  testing::WriteFile(swivel + "/voxel_-0.36_0.02.mat", "");
  testing::WriteFile(dir / "img/chair/0001.jpg", "a photograph, not the library's");
  auto library = Library::Open(dir.path(), LibraryOptions());
  ASSERT_TRUE(library.ok()) << library.status();
  std::vector<std::string> ids;
  for (const ModelSource& model : (*library)->models()) {
    ids.push_back(model.id + "=" + model.category);
  }
  EXPECT_EQ(ids, (std::vector<std::string>{"model/chair/IKEA_SWIVEL/model_-0.36_0.02.obj=chair",
                                           "model/chair/IKEA_SWIVEL/model_0.45_0.07.obj=chair",
                                           "model/chair/IKEA_TEST/model.obj=chair"}));
  std::map<std::string, std::string> left_out;
  for (const LeftOutModel& entry : (*library)->left_out()) left_out[entry.where] = entry.reason;
  EXPECT_EQ(left_out.size(), 5u);
  EXPECT_NE(left_out["model/chair/IKEA_TEST/other.obj"].find("not model.obj"), std::string::npos);
  EXPECT_NE(left_out["model/chair/IKEA_TEST/voxel.mat"].find("voxel"), std::string::npos);
  EXPECT_NE(left_out["model/chair/IKEA_TEST/3d_keypoints.txt"].find("keypoints"),
            std::string::npos);
  EXPECT_NE(left_out["model/chair/IKEA_SWIVEL/voxel_-0.36_0.02.mat"].find("voxel"),
            std::string::npos);
  EXPECT_NE(left_out["model/bed/IKEA_EMPTY"].find("without model.obj"), std::string::npos);
}

TEST(FileLibraryTest, Pix3dVariantsOfOneInstanceShareItsInstanceId) {
  EXPECT_EQ(Pix3dInstanceOf("model/chair/IKEA_MARKUS/model_-0.36_0.02.obj"),
            "model/chair/IKEA_MARKUS");
  EXPECT_EQ(Pix3dInstanceOf("model/chair/IKEA_MARKUS/model.obj"), "model/chair/IKEA_MARKUS");
  // Other libraries' ids are their own instances.
  EXPECT_EQ(Pix3dInstanceOf("chair/model_a.obj"), "chair/model_a.obj");
  EXPECT_EQ(Pix3dInstanceOf("Scopia#kids_desk_chair"), "Scopia#kids_desk_chair");
  EXPECT_EQ(Pix3dInstanceOf("model/chair/X/other.obj"), "model/chair/X/other.obj");
}

TEST(FileLibraryTest, MissingLibraryIsAnError) {
  auto library = Library::Open("/nonexistent/library", LibraryOptions());
  ASSERT_FALSE(library.ok());
  EXPECT_NE(std::string(library.status().message()).find("/nonexistent/library"),
            std::string::npos);
}

}  // namespace
}  // namespace dmask
