#include "synth/synth.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <thread>

#include "absl/strings/str_cat.h"
#include "codec/image_io.h"
#include "dataset/pix3d.h"
#include "renderer/library.h"
#include "renderer/raycaster.h"
#include "synth/camera_prior.h"
#include "synth/scene_parts.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;
using testing::WriteFile;

SynthOptions SmallOptions(const std::string& library, const std::string& out) {
  SynthOptions options;
  options.libraries = {library};
  options.out = out;
  options.images = 8;
  options.seed = 11;
  options.image_size = 96;
  options.supersampling = 1;
  options.jobs = 2;
  options.progress = false;
  return options;
}

double IoU(const cv::Mat1b& a, const cv::Mat1b& b) {
  const int both = cv::countNonZero(a & b), either = cv::countNonZero(a | b);
  return either == 0 ? 1.0 : static_cast<double>(both) / either;
}

std::string Slurp(const std::string& path) {
  auto text = ReadFile(path);
  return text.ok() ? *text : "<missing " + path + ">";
}

TEST(CameraPriorTest, BuiltInTableIsPix3dS1AndDrawsHonourCategories) {
  const CameraPrior& prior = CameraPrior::BuiltIn();
  EXPECT_EQ(prior.rows().size(), 2433u);  // 2,530 less 97 with focal lengths of metres
  std::mt19937_64 random(3);
  int front = 0;
  for (int i = 0; i < 500; ++i) {
    auto draw = prior.Draw({"sofa"}, false, &random);
    ASSERT_TRUE(draw.ok()) << draw.status();
    EXPECT_EQ(draw->category, "sofa");
    EXPECT_GE(draw->azimuth_deg, 0);
    EXPECT_LT(draw->azimuth_deg, 360);
    if (draw->azimuth_deg <= 60 || draw->azimuth_deg >= 300) ++front;
  }
  EXPECT_GT(front, 250);  // Pix3D's cameras face the front
  EXPECT_FALSE(prior.Draw({"lamp"}, false, &random).ok());
  auto bad = CameraPrior::Parse("chair\t1\t2\t3\t0.5\t0.4\n", "t.tsv");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("t.tsv:1"), std::string::npos);
}

// A dataset's rooms once drew from the textures of six models picked by its
// seed (one texture for all of the tuning catalogs' 10 000 images), and the
// networks read pose from that one room. Every texture must be in the pool.
TEST(SynthTest, RoomTexturesAreEveryTextureOfTheLibraries) {
  TempDir dir;
  constexpr int kModels = 10;
  ASSERT_TRUE(MakeDirectories(dir / "library/chair").ok());
  for (int k = 0; k < kModels; ++k) {
    const std::string stem = dir / absl::StrCat("library/chair/chair_", k);
    WriteFile(stem + ".obj", absl::StrCat("mtllib chair_", k,
                                          ".mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\n"
                                          "vt 0 1\nusemtl skin\nf 1/1 2/2 3/3\n"));
    WriteFile(stem + ".mtl", absl::StrCat("newmtl skin\nKd 0 0 0\nmap_Kd chair_", k, ".png\n"));
    ASSERT_TRUE(cv::imwrite(stem + ".png", cv::Mat3b(4, 4, cv::Vec3b(20 * k, 100, 200))));
  }
  std::vector<std::unique_ptr<Library>> libraries;
  std::vector<internal::EligibleModel> models;
  ASSERT_TRUE(
      internal::OpenEligibleModels({dir / "library"}, LibraryOptions(), &libraries, &models).ok());
  ASSERT_EQ(models.size(), static_cast<size_t>(kModels));
  internal::AssetCache assets(&models);
  const auto textures = internal::RoomTextures(models.size(), &assets);
  std::set<std::array<float, 3>> colours;
  for (const auto& texture : textures) {
    const cv::Vec3f colour = (*texture)(0, 0);
    colours.insert({colour[0], colour[1], colour[2]});
  }
  EXPECT_EQ(textures.size(), static_cast<size_t>(kModels));
  EXPECT_EQ(colours.size(), static_cast<size_t>(kModels));
}

// The two halves of the transfer domain must add up to it, and touch disjoint
// fields: a look-only set then differs from Pix3D in its pictures alone.
TEST(SynthDomainTest, ActiveVisionIsItsLookPlusItsSceneAndTheSceneItsThreeParts) {
  auto fields = [](const std::string& name) {
    absl::StatusOr<SynthDomain> domain = SynthDomain::Preset(name);
    EXPECT_TRUE(domain.ok()) << domain.status();
    EXPECT_TRUE(domain->Check().ok()) << name;
    EXPECT_EQ(domain->name, name);
    nlohmann::json json = domain->ToJson();
    json.erase("name");
    return json;
  };
  const nlohmann::json pix3d = fields("pix3d"), both = fields("active-vision"),
                       look = fields("active-vision-look"), scene = fields("active-vision-scene");
  std::set<std::string> look_fields, scene_fields;
  for (const auto& [key, value] : pix3d.items()) {
    if (look[key] != value) look_fields.insert(key);
    if (scene[key] != value) scene_fields.insert(key);
    EXPECT_EQ(both[key], look[key] != value ? look[key] : scene[key]) << key;
  }
  EXPECT_EQ(look_fields,
            (std::set<std::string>{"ambient", "blur", "exposure", "jpeg_quality", "max_lights",
                                   "noise_max", "textured_walls", "wall_lightness"}));
  EXPECT_EQ(scene_fields,
            (std::set<std::string>{"elevation_scale", "fill_scale", "occluders",
                                   "occluder_in_front", "predicted_mask_levels", "truncation"}));
  // The scene's three parts touch disjoint fields and add up to the scene.
  const nlohmann::json cameras = fields("active-vision-cameras"),
                       clutter = fields("active-vision-clutter"),
                       masks = fields("active-vision-masks");
  std::map<std::string, std::set<std::string>> part_fields;
  for (const auto& [key, value] : pix3d.items()) {
    int parts_changing = 0;
    for (const auto& [part, json] :
         {std::pair{"cameras", cameras}, {"clutter", clutter}, {"masks", masks}}) {
      if (json[key] == value) continue;
      part_fields[part].insert(key);
      ++parts_changing;
      EXPECT_EQ(scene[key], json[key]) << key;
    }
    EXPECT_LE(parts_changing, 1) << key;
  }
  EXPECT_EQ(part_fields["cameras"], (std::set<std::string>{"elevation_scale", "fill_scale"}));
  EXPECT_EQ(part_fields["clutter"],
            (std::set<std::string>{"occluders", "occluder_in_front", "truncation"}));
  EXPECT_EQ(part_fields["masks"], (std::set<std::string>{"predicted_mask_levels"}));
  const absl::StatusOr<SynthDomain> unknown = SynthDomain::Preset("avd");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("active-vision-scene"), std::string::npos);
}

TEST(SynthTest, AnnotationsReproduceTheirMasksAndCameras) {
  TempDir dir;
  SynthOptions options =
      SmallOptions(testing::WriteFurnitureLibrary(dir / "library"), dir / "data");
  options.domain.min_occluders = 0;
  options.domain.max_occluders = 0;
  options.domain.truncation = 0;
  auto summary = RunSynth(options);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->images, 8);
  EXPECT_EQ(summary->rendered, 8);

  // The dataset is a Pix3D root: its annotations, files and models all load.
  auto dataset = OpenPix3dDataset(dir / "data");
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ASSERT_EQ(dataset->samples.size(), 8u);
  auto library = Library::Open(dir / "data", LibraryOptions());
  ASSERT_TRUE(library.ok()) << library.status();
  std::map<std::string, const ModelSource*> models;
  for (const ModelSource& model : (*library)->models()) models[model.id] = &model;
  const std::string text = Slurp(dir / "data/pix3d.json");
  const nlohmann::json records = nlohmann::json::parse(text);
  for (size_t i = 0; i < dataset->samples.size(); ++i) {
    const Pix3dSample& sample = dataset->samples[i];
    const nlohmann::json& record = records[i];
    ASSERT_TRUE(sample.has_camera());
    ASSERT_EQ(models.count(sample.model), 1u) << sample.model;
    auto model = (*library)->Load(*models[sample.model]);
    ASSERT_TRUE(model.ok()) << model.status();
    auto caster = RayCaster::Create(model->mesh);
    ASSERT_TRUE(caster.ok());
    Extrinsics extrinsics;
    extrinsics.rotation = sample.rotation;
    extrinsics.translation = sample.translation;
    auto rendered = (*caster)->Render(CameraFromExtrinsics(extrinsics), sample.intrinsics(), false);
    ASSERT_TRUE(rendered.ok()) << rendered.status();
    auto mask = ReadImage(dataset->PathOf(sample.mask), cv::IMREAD_GRAYSCALE);
    ASSERT_TRUE(mask.ok()) << mask.status();
    EXPECT_GE(IoU(rendered->silhouette, *mask > 127), 0.99) << sample.image;
    // The labels are the generating camera's: its centre is at the annotated
    // azimuth and elevation, and the record's angles are the spec's formulas.
    const Eigen::Vector3d centre = -sample.rotation.transpose() * sample.translation;
    const CameraFrame spec =
        CameraFrame::Spec(sample.angles.azimuth_deg, sample.angles.elevation_deg, centre.norm());
    EXPECT_LT((spec.position - centre).norm(), 1e-6 * centre.norm());
    EXPECT_NEAR(record["azimuth"].get<double>(), sample.angles.azimuth_deg, 1e-6);
    EXPECT_NEAR(record["elevation"].get<double>(), sample.angles.elevation_deg, 1e-6);
    EXPECT_NEAR(record["inplane"].get<double>(), sample.angles.inplane_deg, 1e-6);
    // bbox is the visible mask's.
    const cv::Rect box = cv::boundingRect(*mask > 127);
    EXPECT_EQ(sample.bbox[0], box.x);
    EXPECT_EQ(sample.bbox[3], box.y + box.height);
    for (const char* field : {"amodal_mask", "predicted_mask", "normal", "reshading", "depth"}) {
      EXPECT_TRUE(FileExists(dir / ("data/" + record[field].get<std::string>()))) << field;
    }
  }

  // Splits: by image, every image once; by model, no model on both sides.
  std::set<std::string> s1, train_models, test_models;
  for (const char* name : {"pix3d_s1_train.json", "pix3d_s1_test.json"}) {
    auto split = ReadPix3dAnnotations(dir / (std::string("data/splits/") + name));
    ASSERT_TRUE(split.ok()) << split.status();
    for (const Pix3dSample& sample : *split) EXPECT_TRUE(s1.insert(sample.image).second);
  }
  EXPECT_EQ(s1.size(), 8u);
  auto s2_train = ReadPix3dAnnotations(dir / "data/splits/pix3d_s2_train.json");
  auto s2_test = ReadPix3dAnnotations(dir / "data/splits/pix3d_s2_test.json");
  ASSERT_TRUE(s2_train.ok() && s2_test.ok());
  for (const Pix3dSample& sample : *s2_train) train_models.insert(sample.model);
  for (const Pix3dSample& sample : *s2_test) {
    test_models.insert(sample.model);
    EXPECT_TRUE(sample.has_camera());
  }
  for (const std::string& model : test_models) EXPECT_EQ(train_models.count(model), 0u) << model;
  EXPECT_EQ(s2_train->size() + s2_test->size(), 8u);
}

TEST(SynthTest, TheSameSeedGivesTheSameDatasetForAnyJobs) {
  TempDir dir;
  const std::string library = testing::WriteFurnitureLibrary(dir / "library");
  SynthOptions one = SmallOptions(library, dir / "one");
  one.jobs = 1;
  SynthOptions two = SmallOptions(library, dir / "two");
  ASSERT_TRUE(RunSynth(one).ok());
  ASSERT_TRUE(RunSynth(two).ok());
  const std::string annotations = Slurp(dir / "one/pix3d.json");
  ASSERT_EQ(annotations, Slurp(dir / "two/pix3d.json"));
  for (const nlohmann::json& record : nlohmann::json::parse(annotations)) {
    for (const char* field : {"img", "mask", "predicted_mask", "normal", "depth"}) {
      const std::string path = record[field].get<std::string>();
      EXPECT_EQ(Slurp(dir / ("one/" + path)), Slurp(dir / ("two/" + path))) << path;
    }
  }
  SynthOptions other = SmallOptions(library, dir / "three");
  other.seed = 12;
  ASSERT_TRUE(RunSynth(other).ok());
  EXPECT_NE(annotations, Slurp(dir / "three/pix3d.json"));
}

TEST(SynthTest, WallPhotographsChangeTheWallsAndNothingElse) {
  TempDir dir;
  const std::string library = testing::WriteFurnitureLibrary(dir / "library");
  cv::Mat3b picture(48, 64);
  cv::RNG(7).fill(picture, cv::RNG::UNIFORM, 0, 256);
  ASSERT_TRUE(cv::imwrite(dir / "photo.png", picture));
  ASSERT_TRUE(RunSynth(SmallOptions(library, dir / "plain")).ok());
  SynthOptions photos = SmallOptions(library, dir / "photos");
  photos.wall_photos = {dir / "photo.png"};
  photos.photo_walls = 1;
  ASSERT_TRUE(RunSynth(photos).ok());
  // Never drawn, the photographs change nothing: their draws are apart.
  SynthOptions never = photos;
  never.out = dir / "never";
  never.photo_walls = 0;
  ASSERT_TRUE(RunSynth(never).ok());

  const std::string annotations = Slurp(dir / "plain/pix3d.json");
  ASSERT_EQ(Slurp(dir / "photos/pix3d.json"), annotations);
  int changed = 0, images = 0;
  for (const nlohmann::json& record : nlohmann::json::parse(annotations)) {
    for (const char* field :
         {"mask", "amodal_mask", "predicted_mask", "normal", "reshading", "depth"}) {
      const std::string path = record[field].get<std::string>();
      EXPECT_EQ(Slurp(dir / ("photos/" + path)), Slurp(dir / ("plain/" + path))) << path;
    }
    const std::string image = record["img"].get<std::string>();
    EXPECT_EQ(Slurp(dir / ("never/" + image)), Slurp(dir / ("plain/" + image))) << image;
    changed += Slurp(dir / ("photos/" + image)) != Slurp(dir / ("plain/" + image));
    ++images;
  }
  EXPECT_GE(changed, images / 2) << "the walls hardly showed the photograph";

  // synth.json names each photograph with its content hash; without any it says nothing.
  const nlohmann::json config = nlohmann::json::parse(Slurp(dir / "photos/synth.json"));
  ASSERT_EQ(config["wall_photos"].size(), 1u);
  EXPECT_EQ(config["wall_photos"][0]["name"], "photo.png");
  EXPECT_EQ(config["wall_photos"][0]["xxh3"].get<std::string>().size(), 32u);
  EXPECT_EQ(config["photo_walls"], 1.0);
  EXPECT_FALSE(nlohmann::json::parse(Slurp(dir / "plain/synth.json")).contains("wall_photos"));
  // Another photograph at the same path is another dataset.
  cv::RNG(8).fill(picture, cv::RNG::UNIFORM, 0, 256);
  ASSERT_TRUE(cv::imwrite(dir / "photo.png", picture));
  auto result = RunSynth(photos);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("'wall_photos'"), std::string::npos) << result.status();
  // A file that is no picture is refused by name.
  WriteFile(dir / "notes.jpg", "not a picture");
  photos.wall_photos = {dir / "notes.jpg"};
  photos.out = dir / "bad";
  result = RunSynth(photos);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("notes.jpg"), std::string::npos) << result.status();
  EXPECT_FALSE(FileExists(dir / "bad/synth.json"));
}

TEST(SynthTest, AKilledRunResumesToTheSameDataset) {
  TempDir dir;
  const std::string library = testing::WriteFurnitureLibrary(dir / "library");
  constexpr int kImages = 120;
  const std::string command = testing::DmaskBinary() + " synth --library " + library + " --out " +
                              (dir / "killed") + " --images " + std::to_string(kImages) +
                              " --seed 5 --size 96 --jobs 2";
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command + " > /dev/null 2>&1").c_str(), nullptr);
    ::_exit(127);
  }
  // Kill it once a few images are journaled.
  int journaled = 0;
  for (int wait = 0; wait < 3000 && journaled < 5; ++wait) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::ifstream journal(dir / "killed/journal.jsonl");
    std::string line;
    journaled = 0;
    while (std::getline(journal, line)) ++journaled;
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it was killed";
  ASSERT_FALSE(FileExists(dir / "killed/pix3d.json"));
  // A torn last line, as a kill mid-write leaves, is cut off too.
  {
    std::ofstream journal(dir / "killed/journal.jsonl", std::ios::app);
    journal << "{\"index\": 3, \"img\": \"img/ch";
  }
  std::string output;
  ASSERT_EQ(testing::RunCommand(command + " --json", &output), 0) << output;
  const nlohmann::json summary = nlohmann::json::parse(output);
  EXPECT_EQ(summary["images"], kImages);
  EXPECT_LT(summary["rendered"].get<int>(), kImages);

  SynthOptions whole = SmallOptions(library, dir / "whole");
  whole.images = kImages;
  whole.seed = 5;
  whole.supersampling = 2;
  ASSERT_TRUE(RunSynth(whole).ok());
  const std::string annotations = Slurp(dir / "whole/pix3d.json");
  ASSERT_EQ(Slurp(dir / "killed/pix3d.json"), annotations);
  for (const nlohmann::json& record : nlohmann::json::parse(annotations)) {
    const std::string path = record["img"].get<std::string>();
    EXPECT_EQ(Slurp(dir / ("killed/" + path)), Slurp(dir / ("whole/" + path))) << path;
  }
}

TEST(SynthTest, BadInputsGiveClearErrors) {
  TempDir dir;
  // A library with nothing of Pix3D's categories.
  ASSERT_TRUE(MakeDirectories(dir / "lamps/lamp").ok());
  testing::WriteObj(testing::MakeIcosphere(1), dir / "lamps/lamp/globe.obj");
  auto result = RunSynth(SmallOptions(dir / "lamps", dir / "out"));
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("no model of a Pix3D category"), std::string::npos)
      << result.status();
  // An output folder made with other options is refused, naming the field.
  const std::string library = testing::WriteFurnitureLibrary(dir / "library");
  SynthOptions options = SmallOptions(library, dir / "data");
  options.images = 2;
  ASSERT_TRUE(RunSynth(options).ok());
  options.seed = 99;
  result = RunSynth(options);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("'seed'"), std::string::npos) << result.status();
  // A missing library, a corrupt annotation file, a missing image.
  options.libraries = {dir / "nowhere"};
  EXPECT_FALSE(RunSynth(options).ok());
  testing::WriteFile(dir / "data/pix3d.json", "[{\"img\": ");
  auto opened = OpenPix3dDataset(dir / "data");
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("pix3d.json"), std::string::npos);
  options.seed = 11;
  options.libraries = {library};
  ASSERT_TRUE(RunSynth(options).ok());  // rewrites the annotations
  const nlohmann::json records = nlohmann::json::parse(Slurp(dir / "data/pix3d.json"));
  ASSERT_EQ(::unlink((dir / ("data/" + records[0]["img"].get<std::string>())).c_str()), 0);
  opened = OpenPix3dDataset(dir / "data");
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find(records[0]["img"].get<std::string>()),
            std::string::npos);
  // ...which a rerun makes again.
  auto rerun = RunSynth(options);
  ASSERT_TRUE(rerun.ok());
  EXPECT_EQ(rerun->rendered, 1);
  EXPECT_TRUE(OpenPix3dDataset(dir / "data").ok());
}

}  // namespace
}  // namespace dmask
