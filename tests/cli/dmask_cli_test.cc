// The dmask binary as a user runs it: exit codes, one-line errors, outputs.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::RunCommand;
using testing::TempDir;

int Dmask(const std::string& arguments, std::string* output) {
  return RunCommand(testing::DmaskBinary() + " " + arguments, output);
}

// The JSON objects of a batch command's output, one a line (stderr's lines
// interleave in `output` and are passed over).
std::vector<nlohmann::json> JsonLines(const std::string& output) {
  std::istringstream lines(output);
  std::vector<nlohmann::json> results;
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.empty() && line[0] == '{') results.push_back(nlohmann::json::parse(line));
  }
  return results;
}

TEST(DmaskCliTest, EverySubcommandHasHelp) {
  std::string output;
  for (const char* command : {"render", "precompute", "verify", "info", "export", "merge", "sheet",
                              "dataset", "synth", "features", "train-midlevel", "eval-midlevel",
                              "train", "eval", "pose", "scene walk", "scene fuse", "scene label"}) {
    EXPECT_EQ(Dmask(std::string(command) + " --help", &output), 0) << command;
    EXPECT_NE(output.find("usage: dmask " + std::string(command)), std::string::npos) << output;
  }
  EXPECT_EQ(Dmask("help", &output), 0);
  EXPECT_EQ(Dmask("", &output), 2);
  EXPECT_EQ(Dmask("frobnicate", &output), 2);
  EXPECT_NE(output.find("unknown command 'frobnicate'"), std::string::npos);
  EXPECT_EQ(Dmask("scene", &output), 2);
  EXPECT_NE(output.find("needs a subcommand: fuse, label, walk"), std::string::npos) << output;
}

// dmask starts in tens of milliseconds because it loads neither libtorch nor
// imgcodecs (bench/startup_bench.cc); the networks' commands go to dmask-net.
TEST(DmaskCliTest, LoadsNeitherLibtorchNorImgcodecsAndHandsNetworkCommandsOn) {
  std::string output;
  ASSERT_EQ(RunCommand("ldd " + testing::DmaskBinary(), &output), 0) << output;
  EXPECT_EQ(output.find("libtorch"), std::string::npos) << output;
  EXPECT_EQ(output.find("libopencv_imgcodecs"), std::string::npos) << output;

  // Alone in a folder, dmask still runs its own commands and says plainly
  // why it cannot run the others.
  TempDir dir;
  const std::string lone = dir / "dmask";
  ASSERT_EQ(RunCommand("cp " + testing::DmaskBinary() + " " + lone, &output), 0) << output;
  EXPECT_EQ(RunCommand(lone + " train --help", &output), 0) << output;
  EXPECT_EQ(RunCommand(lone + " train --stage 1 --dataset d --features f --out o", &output), 1);
  EXPECT_NE(output.find("dmask train: needs the pose networks, run by " + (dir / "dmask-net")),
            std::string::npos)
      << output;
  // Through dmask-net beside the real dmask, the same command fails on its
  // options, as dmask-net reads them.
  EXPECT_EQ(Dmask("train --stage 1 --dataset d --out o", &output), 2);
  EXPECT_NE(output.find("training needs --features FILE"), std::string::npos) << output;
}

TEST(DmaskCliTest, BadOptionValuesGiveAOneLineReasonAndExitCode2) {
  TempDir dir;
  testing::WriteObj(testing::MakeBox({1, 1, 1}), dir / "box.obj");
  const std::string mesh = dir / "box.obj";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"render " + mesh + " --out " + dir / "o" + " --size 3",
       "--size must be an integer in 8..1024"},
      {"render " + mesh + " --out " + dir / "o" + " --size abc", "got 'abc'"},
      {"render " + mesh + " --out " + dir / "o" + " --distance 0.5", "--distance"},
      {"render " + mesh + " --out " + dir / "o" + " --azimuth-bins 0", "--azimuth-bins"},
      {"render " + mesh + " --out " + dir / "o" + " --colour red", "unknown option --colour"},
      {"render " + mesh, "--out is required"},
      {"render --out " + dir / "o", "exactly one MESH"},
      {"precompute " + mesh + " --cache " + dir / "c" + " --shard 3/3", "--shard must be K/N"},
      {"precompute " + mesh + " --cache " + dir / "c" + " --shard x", "--shard must be K/N"},
      {"precompute " + mesh + " --cache " + dir / "c" + " --jobs -1", "--jobs"},
      {"precompute " + mesh + " --cache " + dir / "c" + " --max-triangles 0", "--max-triangles"},
      {"precompute " + mesh, "--cache is required"},
      {"verify", "--cache is required"},
      {"verify --cache c --library a b", "takes no operands, got 'b'"},
      {"train --stage 2 --dataset d --features f --out o", "stage 2 needs --cache FILE"},
      {"train --stage 2 --dataset d --features f --out o --cache c --fraction 0.5",
       "--fraction is stage 1's"},
      {"train --stage 2 --dataset d --features f --out o --cache c --mirror-features m",
       "--mirror-features is stage 1's; stage 2 reads the crops alone"},
      {"train --stage 2 --dataset d --features f --out o --cache c --rgb-blocks 2",
       "--rgb-blocks is stage 1's"},
      {"train --stage 3 --dataset d --features f --out o", "--stage must be 1 or 2"},
      {"train --stage 1 --dataset d --features f --out o --cache c", "--cache is for --stage 2"},
      {"eval --dataset d --features f --model m --cad guessed", "unknown 'guessed'"},
      {"train --stage 1 --dataset d --features f --out o --variant resnet", "unknown 'resnet'"},
      {"train --stage 1 --dataset d --out o", "training needs --features FILE"},
      {"train --stage 1 --dataset d --features f --out o --jobs 0",
       "--jobs must be an integer in 1..1024"},
      {"train --dataset d --features f --out o", "--stage is required"},
      {"eval --features f", "--dataset is required"},
      {"eval --dataset d --features f --model m --refine", "--refine needs --cache FILE"},
      {"train --stage 1 --dataset d --out o --input rgb --features f", "give no --features"},
      {"train-midlevel --task curvature --dataset d --out o", "unknown 'curvature'"},
      {"eval-midlevel --dataset d", "--encoder is required"},
      {"eval-midlevel --encoder e --dataset d --pictures 65",
       "--pictures must be an integer in 0..64"},
      {"features --dataset d --out o", "--encoder is required"},
      {"features --dataset d --out o --encoder normal", "--encoder takes TASK=PATH"},
      {"features --dataset d --out o --encoder normal=n.pt --input-size 8", "--input-size"},
  };
  std::string output;
  for (const auto& [arguments, words] : cases) {
    EXPECT_EQ(Dmask(arguments, &output), 2) << arguments << "\n" << output;
    EXPECT_NE(output.find(words), std::string::npos) << arguments << "\n" << output;
    EXPECT_EQ(std::count(output.begin(), output.end(), '\n'), 1) << output;
  }
}

TEST(DmaskCliTest, RuntimeFailuresExitNonZeroNamingTheFile) {
  TempDir dir;
  std::string output;
  EXPECT_EQ(Dmask("render " + dir / "missing.obj --out " + dir / "o", &output), 1);
  EXPECT_NE(output.find("missing.obj"), std::string::npos);
  testing::WriteFile(dir / "points.obj", "v 0 0 0\nv 1 0 0\np 1\n");
  EXPECT_EQ(Dmask("render " + dir / "points.obj --out " + dir / "o", &output), 1);  // not usage
  EXPECT_NE(output.find("no usable triangles"), std::string::npos) << output;
  testing::WriteFile(dir / "bad.dmask", "garbage");
  EXPECT_NE(Dmask("verify --cache " + dir / "bad.dmask", &output), 0);
  EXPECT_NE(output.find("bad.dmask"), std::string::npos);
  EXPECT_NE(Dmask("info --cache " + dir / "none.dmask", &output), 0);
}

TEST(DmaskCliTest, AnUnreadableMeshIsAnErrorNamingIt) {
  // Root reads every file, so run dmask as nobody on a file only root may read.
  if (::geteuid() != 0 || ::access("/usr/bin/setpriv", X_OK) != 0) {
    GTEST_SKIP() << "needs root and setpriv";
  }
  TempDir dir;
  ::chmod(dir.path().c_str(), 0755);
  testing::WriteObj(testing::MakeBox({1, 1, 1}), dir / "secret.obj");
  ::chmod((dir / "secret.obj").c_str(), 0600);
  const std::string as_nobody = "/usr/bin/setpriv --reuid=65534 --regid=65534 --clear-groups ";
  std::string output;
  if (RunCommand(as_nobody + testing::DmaskBinary() + " help", &output) != 0) {
    GTEST_SKIP() << "nobody cannot run " << testing::DmaskBinary();
  }
  const int status = RunCommand(as_nobody + testing::DmaskBinary() + " render " +
                                    dir / "secret.obj" + " --out " + dir / "out",
                                &output);
  EXPECT_EQ(status, 1) << output;
  EXPECT_NE(output.find("secret.obj' is not readable"), std::string::npos) << output;
}

TEST(DmaskCliTest, RenderWritesTheGridAndASheet) {
  TempDir dir;
  testing::WriteObj(testing::MakeSymmetricChair(), dir / "chair.obj");
  std::string output;
  ASSERT_EQ(Dmask("render " + dir / "chair.obj" + " --out " + dir / "masks" +
                      " --azimuth-bins 5 --elevation-bins 3 --size 64 --sheet " +
                      dir / "sheet.png" + " --json",
                  &output),
            0)
      << output;
  const auto json = nlohmann::json::parse(output);
  EXPECT_EQ(json["masks"], 15);
  EXPECT_TRUE(FileExists(dir / "masks/azimuth_4_Elevation2.png"));
  EXPECT_FALSE(FileExists(dir / "masks/azimuth_5_Elevation0.png"));
  EXPECT_TRUE(FileExists(dir / "sheet.png"));
}

TEST(DmaskCliTest, PrecomputeInfoVerifyExportSheetMerge) {
  TempDir dir;
  const std::string library = dir / "library";
  ::mkdir(library.c_str(), 0755);
  ::mkdir((library + "/sofa").c_str(), 0755);
  testing::WriteObj(testing::MakeBox({1, 0.4f, 0.5f}), library + "/sofa/a.obj");
  testing::WriteObj(testing::MakeBox({1, 0.5f, 0.4f}), library + "/sofa/b.obj");
  std::string output;
  const std::string cache = dir / "cache.dmask";
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + cache + " --size 32 --json", &output), 0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["models"], 2);
  ASSERT_EQ(Dmask("info --cache " + cache + " --json --models", &output), 0) << output;
  const auto info = nlohmann::json::parse(output);
  EXPECT_EQ(info["categories"]["sofa"], 2);
  EXPECT_EQ(info["options"]["mask_size"], 32);
  ASSERT_EQ(Dmask("verify --cache " + cache + " --json", &output), 0) << output;
  EXPECT_TRUE(nlohmann::json::parse(output)["ok"].get<bool>());
  ASSERT_EQ(Dmask("export --cache " + cache + " --out " + dir / "export", &output), 0) << output;
  EXPECT_TRUE(FileExists(dir / "export/sofa/sofa__a.obj/azimuth_3_Elevation1.png"));
  ASSERT_EQ(Dmask("sheet --cache " + cache + " --model sofa/b.obj --out " + dir / "s.png", &output),
            0)
      << output;
  EXPECT_NE(Dmask("sheet --cache " + cache + " --model nope --out " + dir / "s.png", &output), 0);
  EXPECT_NE(output.find("'nope' is not in cache"), std::string::npos);
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + dir / "s0.dmask --size 32 --shard 0/2",
                  &output),
            0);
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + dir / "s1.dmask --size 32 --shard 1/2",
                  &output),
            0);
  ASSERT_EQ(
      Dmask("merge --out " + dir / "m.dmask " + dir / "s0.dmask " + dir / "s1.dmask", &output), 0)
      << output;
  EXPECT_TRUE(*ReadFile(dir / "m.dmask") == *ReadFile(cache));
  {
    // Another run holds the cache: refused at once, exit status 75 (run it again).
    auto held = FileLock::TryAcquire(cache + ".lock", "this test");
    ASSERT_TRUE(held.ok()) << held.status();
    EXPECT_EQ(Dmask("precompute " + library + " --cache " + cache + " --size 32", &output), 75);
    EXPECT_NE(output.find("another precompute is writing"), std::string::npos) << output;
  }
  testing::WriteFile(library + "/sofa/broken.obj", "v 0 0 0\nf 1 1 1\n");
  EXPECT_EQ(Dmask("precompute " + library + " --cache " + dir / "strict.dmask --size 32 --strict",
                  &output),
            1);
  EXPECT_NE(output.find("which --strict refuses (first: sofa/broken.obj"), std::string::npos)
      << output;
  ::unlink((library + "/sofa/broken.obj").c_str());
  // One shard alone is refused, naming the missing one, and writes nothing.
  EXPECT_EQ(Dmask("merge --out " + dir / "short.dmask " + dir / "s0.dmask", &output), 1);
  EXPECT_NE(output.find("shard 1 of 2 is missing"), std::string::npos) << output;
  EXPECT_FALSE(FileExists(dir / "short.dmask"));
  // verify --library: the whole cache covers the library, a shard does not.
  ASSERT_EQ(Dmask("verify --cache " + cache + " --library " + library + " --json", &output), 0)
      << output;
  EXPECT_TRUE(nlohmann::json::parse(output)["library"]["exact"].get<bool>());
  ASSERT_EQ(Dmask("info --cache " + dir / "s0.dmask --json", &output), 0) << output;
  const int in_first = nlohmann::json::parse(output)["models"].get<int>();
  const std::string part = in_first < 2 ? "s0.dmask" : "s1.dmask";  // one lacks a model
  EXPECT_EQ(Dmask("verify --cache " + dir / part + " --library " + library, &output), 1);
  EXPECT_NE(output.find(absl::StrCat("does not cover the library (2 models): ",
                                     in_first < 2 ? 2 - in_first : 2, " missing")),
            std::string::npos)
      << output;
}

TEST(DmaskCliTest, DatasetStatsOfTheRealS1Split) {
  const std::string path = testing::SharedPix3dFile("pix3d_s1_test.json");
  if (path.empty()) GTEST_SKIP() << testing::kNoSharedPix3d;
  TempDir dir;
  std::string output;
  ASSERT_EQ(Dmask("dataset stats " + path + " --json --plot " + dir / "plot.png", &output), 0)
      << output;
  const auto stats = nlohmann::json::parse(output);
  EXPECT_EQ(stats["samples"], 2530);
  EXPECT_EQ(stats["per_category"]["chair"], 1165);
  EXPECT_GT(stats["front_fraction"].get<double>(), 0.5);
  EXPECT_TRUE(FileExists(dir / "plot.png"));
  ASSERT_EQ(Dmask("dataset stats " + path + " --category bed", &output), 0) << output;
  EXPECT_NE(output.find("213 samples"), std::string::npos) << output;
  // The protocol's halves: the even image numbers and the odd ones.
  ASSERT_EQ(
      Dmask("dataset stats " + path + " --split even --json --cameras-out " + dir / "even.tsv",
            &output),
      0)
      << output;
  const int64_t even = nlohmann::json::parse(output)["samples"];
  ASSERT_EQ(Dmask("dataset stats " + path + " --split odd --json", &output), 0) << output;
  EXPECT_EQ(even + nlohmann::json::parse(output)["samples"].get<int64_t>(), 2530);
  EXPECT_EQ(even, 1265);
  EXPECT_NE(ReadFile(dir / "even.tsv")->find("1220 kept"), std::string::npos);
  EXPECT_EQ(Dmask("dataset stats " + path + " --split tuning", &output), 2);
  EXPECT_EQ(Dmask("dataset stats " + dir / "missing.json", &output), 1);
  EXPECT_NE(output.find("missing.json"), std::string::npos);
}

TEST(DmaskCliTest, SynthThenPrecomputeAndStatsOnTheDatasetAsAPix3dRoot) {
  TempDir dir;
  const std::string library = dir / "library";
  ::mkdir(library.c_str(), 0755);
  ::mkdir((library + "/chair").c_str(), 0755);
  testing::WriteObj(testing::MakeSymmetricChair(), library + "/chair/a.obj");
  std::string output;
  ASSERT_EQ(Dmask("synth --library " + library + " --out " + dir / "data" +
                      " --images 3 --size 64 --supersampling 1 --json",
                  &output),
            0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["images"], 3);
  ASSERT_EQ(Dmask("dataset stats " + dir / "data/splits/pix3d_s1_train.json --json", &output), 0)
      << output;
  ASSERT_EQ(Dmask("dataset sheet " + dir / "data --out " + dir / "sheet.png", &output), 0)
      << output;
  EXPECT_TRUE(FileExists(dir / "sheet.png"));
  // The dataset is a Pix3D root: its models precompute like Pix3D's.
  ASSERT_EQ(
      Dmask("precompute " + dir / "data --cache " + dir / "c.dmask --size 32 --json", &output), 0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["models"], 1);
  EXPECT_EQ(
      Dmask("synth --library " + library + " --out " + dir / "x --images 1 --domain moon", &output),
      2);
  EXPECT_NE(output.find("unknown 'moon'"), std::string::npos) << output;
}

TEST(DmaskCliTest, SceneWalkFuseAndLabelMakeADatasetThatPrecomputes) {
  TempDir dir;
  const std::string library = testing::WriteFurnitureLibrary(dir / "library");
  std::string output;
  ASSERT_EQ(Dmask("scene walk --library " + library + " --out " + dir / "walk" +
                      " --width 96 --height 72 --grid-step 1.5 --orientations 6 --json",
                  &output),
            0)
      << output;
  EXPECT_GT(nlohmann::json::parse(output)["object_views"].get<int>(), 0) << output;
  const std::string scene = dir / "walk/scenes/000";
  ASSERT_EQ(Dmask("scene fuse --poses " + scene + "/sparse --out " + scene + "/scene.ply --json",
                  &output),
            0)
      << output;
  EXPECT_GT(nlohmann::json::parse(output)["points"].get<int>(), 100) << output;
  ASSERT_EQ(Dmask("scene label --boxes " + scene + "/labels/scene.json --poses " + scene +
                      "/scene.json --out " + dir / "labelled" + " --min-visible 20 --sheet " +
                      dir / "labels.png --json",
                  &output),
            0)
      << output;
  const nlohmann::json summary = nlohmann::json::parse(output);
  EXPECT_GT(summary["labelled"].get<int>(), 0) << output;
  EXPECT_TRUE(FileExists(dir / "labels.png"));
  // The labelled dataset is a Pix3D root: its models precompute like Pix3D's.
  ASSERT_EQ(
      Dmask("precompute " + dir / "labelled --cache " + dir / "c.dmask --size 32 --json", &output),
      0)
      << output;
  // --boxes and --poses come in pairs.
  EXPECT_EQ(
      Dmask("scene label --boxes " + scene + "/labels/scene.json --out " + dir / "x", &output), 2);
}

TEST(DmaskCliTest, PoseFromAMaskAloneWithAGivenOrARetrievedModel) {
  TempDir dir;
  const std::string library = dir / "library";
  ::mkdir(library.c_str(), 0755);
  ::mkdir((library + "/chair").c_str(), 0755);
  testing::WriteObj(testing::MakeSymmetricChair(), library + "/chair/chair.obj");
  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/chair/tall.obj");
  std::string output;
  const std::string cache = dir / "cache.dmask";
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + cache, &output), 0) << output;
  ASSERT_EQ(Dmask("export --cache " + cache + " --out " + dir / "export", &output), 0);
  const std::string query = dir / "export/chair/chair__chair.obj/azimuth_2_Elevation1.png";

  ASSERT_EQ(
      Dmask("pose --cache " + cache + " --mask " + query + " --cad chair/chair.obj --refine --json",
            &output),
      0)
      << output;
  nlohmann::json json = nlohmann::json::parse(output);
  EXPECT_EQ(json["cad_id"], "chair/chair.obj");
  EXPECT_EQ(json["cad_retrieved"], false);
  EXPECT_EQ(json["azimuth_bin"], 2);
  EXPECT_EQ(json["elevation_bin"], 1);
  ASSERT_TRUE(json.contains("refined")) << json;
  // The D-mask's own view: the refined angles stay at its bin centre.
  EXPECT_NEAR(json["refined"]["azimuth_deg"].get<double>(), 80.0, 3.0);
  EXPECT_NEAR(json["refined"]["elevation_deg"].get<double>(), 30.0, 3.0);
  EXPECT_GT(json["refined"]["iou"].get<double>(), 0.9);
  EXPECT_EQ(json["refined"]["fit"], json["refined"]["iou"]);  // no view prior

  // A view prior (a camera table) that favours the view: the fit rises above
  // the IoU; a table that does not parse is named.
  testing::WriteFile(dir / "cameras.tsv", "chair\t80\t30\t0\t50\t0.5\t1.33\n");
  ASSERT_EQ(Dmask("pose --cache " + cache + " --mask " + query +
                      " --cad chair/chair.obj --refine --json --view-prior " + dir / "cameras.tsv",
                  &output),
            0)
      << output;
  json = nlohmann::json::parse(output);
  EXPECT_GT(json["refined"]["fit"].get<double>(), json["refined"]["iou"].get<double>());
  testing::WriteFile(dir / "bad.tsv", "chair\t80\n");
  EXPECT_NE(Dmask("pose --cache " + cache + " --mask " + query +
                      " --cad chair/chair.obj --refine --view-prior " + dir / "bad.tsv",
                  &output),
            0);
  EXPECT_NE(output.find(dir / "bad.tsv:1"), std::string::npos) << output;

  // Retrieved (exact, no index), then a batch with errors in place.
  ASSERT_EQ(Dmask("pose --cache " + cache + " --mask " + query + " --exact --json", &output), 0)
      << output;
  json = nlohmann::json::parse(output);
  EXPECT_EQ(json["cad_id"], "chair/chair.obj");
  EXPECT_EQ(json["cad_retrieved"], true);
  EXPECT_FALSE(json.contains("refined"));
  testing::WriteFile(dir / "queries.txt", query + " chair\n" + dir / "missing.png\n" + query +
                                              " chair chair/nothing.obj\n" + query +
                                              " chair chair/tall.obj\n");
  EXPECT_EQ(
      Dmask("pose --cache " + cache + " --queries " + dir / "queries.txt" + " --exact", &output),
      1);
  const std::vector<nlohmann::json> results = JsonLines(output);
  ASSERT_EQ(results.size(), 4u) << output;
  EXPECT_EQ(results[0]["cad_id"], "chair/chair.obj");
  EXPECT_NE(results[1]["error"].get<std::string>().find("missing.png"), std::string::npos);
  EXPECT_NE(results[2]["error"].get<std::string>().find("chair/nothing.obj"), std::string::npos);
  EXPECT_EQ(results[3]["cad_id"], "chair/tall.obj");
  EXPECT_EQ(results[3]["cad_retrieved"], false);

  // The same mask as 16-bit grey, RGBA and 1-bit PNGs gives the same answer.
  const cv::Mat grey = cv::imread(query, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(grey.empty());
  cv::Mat wide, rgba;
  grey.convertTo(wide, CV_16U, 257.0);
  cv::cvtColor(grey, rgba, cv::COLOR_GRAY2BGRA);
  ASSERT_TRUE(cv::imwrite(dir / "wide.png", wide));
  ASSERT_TRUE(cv::imwrite(dir / "rgba.png", rgba));
  ASSERT_TRUE(cv::imwrite(dir / "bilevel.png", grey, {cv::IMWRITE_PNG_BILEVEL, 1}));
  for (const char* name : {"wide.png", "rgba.png", "bilevel.png"}) {
    ASSERT_EQ(Dmask("pose --cache " + cache + " --mask " + dir / name + " --exact --json", &output),
              0)
        << name << ": " << output;
    const nlohmann::json same = nlohmann::json::parse(output);
    EXPECT_EQ(same["cad_id"], "chair/chair.obj") << name;
    EXPECT_EQ(same["azimuth_bin"], 2) << name;
    EXPECT_EQ(same["elevation_bin"], 1) << name;
  }

  // A palette PNG (16×16, black and white, an 8×12 object) and a mask that is
  // all object are answered too.
  testing::WriteFile(
      dir / "palette.png",
      std::string("\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00"
                  "\x10\x00\x00\x00\x10\x08\x03\x00\x00\x00\x28\x2d\x0f\x53\x00\x00\x00\x06\x50"
                  "\x4c\x54\x45\x00\x00\x00\xff\xff\xff\xa5\xd9\x9f\xdd\x00\x00\x00\x12\x49\x44"
                  "\x41\x54\x78\x9c\x63\x60\x20\x0a\x30\x42\xc1\x70\x10\xc0\x0b\x00\x34\x10\x00"
                  "\x61\xf0\xb1\x49\x9e\x00\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60\x82",
                  93));
  cv::imwrite(dir / "full.png", cv::Mat1b(40, 30, uint8_t{255}));
  for (const char* name : {"palette.png", "full.png"}) {
    ASSERT_EQ(Dmask("pose --cache " + cache + " --mask " + dir / name +
                        " --cad chair/chair.obj --refine --json",
                    &output),
              0)
        << name << ": " << output;
    EXPECT_EQ(nlohmann::json::parse(output)["cad_id"], "chair/chair.obj") << name;
  }

  // An empty mask is refused, naming the file; so is a cache-less call.
  cv::imwrite(dir / "empty.png", cv::Mat1b::zeros(32, 32));
  EXPECT_EQ(Dmask("pose --cache " + cache + " --mask " + dir / "empty.png --exact", &output), 1);
  EXPECT_NE(output.find("empty.png"), std::string::npos) << output;
  EXPECT_EQ(Dmask("pose --mask " + query, &output), 2);
}

TEST(DmaskCliTest, RetrieveExactFindsTheModelOfAnExportedMask) {
  TempDir dir;
  const std::string library = dir / "library";
  ::mkdir(library.c_str(), 0755);
  ::mkdir((library + "/chair").c_str(), 0755);
  ::mkdir((library + "/table").c_str(), 0755);
  testing::WriteObj(testing::MakeSymmetricChair(), library + "/chair/chair.obj");
  testing::WriteObj(testing::MakeBox({1, 0.1f, 0.6f}), library + "/table/flat.obj");
  std::string output;
  const std::string cache = dir / "cache.dmask";
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + cache + " --size 64", &output), 0);
  ASSERT_EQ(Dmask("export --cache " + cache + " --out " + dir / "export", &output), 0);
  const std::string query = dir / "export/chair/chair__chair.obj/azimuth_2_Elevation1.png";

  ASSERT_EQ(Dmask("retrieve --cache " + cache + " --mask " + query +
                      " --exact --top 2 --json --sheet " + dir / "sheet.png",
                  &output),
            0)
      << output;
  const auto json = nlohmann::json::parse(output);
  ASSERT_EQ(json["hits"].size(), 2u);
  EXPECT_EQ(json["hits"][0]["model_id"], "chair/chair.obj");
  EXPECT_EQ(json["hits"][0]["azimuth_bin"], 2);
  EXPECT_EQ(json["hits"][0]["elevation_bin"], 1);
  EXPECT_EQ(json["models"].size(), 2u);
  EXPECT_TRUE(FileExists(dir / "sheet.png"));
  // A view prior that favours the hit's own view keeps it first; a camera
  // table that does not parse is named.
  testing::WriteFile(dir / "cameras.tsv", "chair\t80\t30\t0\t50\t0.5\t1.33\n");
  ASSERT_EQ(Dmask("retrieve --cache " + cache + " --mask " + query +
                      " --exact --json --view-prior " + dir / "cameras.tsv",
                  &output),
            0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["hits"][0]["azimuth_bin"], 2);
  testing::WriteFile(dir / "bad.tsv", "chair\n");
  EXPECT_NE(Dmask("retrieve --cache " + cache + " --mask " + query + " --exact --view-prior " +
                      dir / "bad.tsv",
                  &output),
            0);
  EXPECT_NE(output.find(dir / "bad.tsv:1"), std::string::npos) << output;

  // Batch: one JSON line per query, in order, errors in place.
  ASSERT_EQ(Dmask("export --cache " + cache + " --out '" + dir / "with space" + "'", &output), 0);
  const std::string spaced = dir / "with space/chair/chair__chair.obj/azimuth_2_Elevation1.png";
  testing::WriteFile(dir / "queries.txt", query + " table\n" + dir / "missing.png\n" + query +
                                              "\n" + query + " sofa\n" + spaced + "\n" + spaced +
                                              " chair\n");
  EXPECT_EQ(Dmask("retrieve --cache " + cache + " --queries " + dir / "queries.txt" + " --exact",
                  &output),
            1);
  const std::vector<nlohmann::json> results = JsonLines(output);
  ASSERT_EQ(results.size(), 6u) << output;
  EXPECT_EQ(results[0]["hits"][0]["model_id"], "table/flat.obj");
  EXPECT_NE(results[1]["error"].get<std::string>().find("missing.png"), std::string::npos);
  EXPECT_EQ(results[2]["hits"][0]["model_id"], "chair/chair.obj");
  EXPECT_NE(results[3]["error"].get<std::string>().find("the gallery has: chair, table"),
            std::string::npos);
  EXPECT_EQ(results[4]["hits"][0]["model_id"], "chair/chair.obj") << results[4];
  EXPECT_EQ(results[5]["category"], "chair");
  EXPECT_EQ(results[5]["hits"][0]["model_id"], "chair/chair.obj") << results[5];

  // Without --exact the index is needed: missing, then built.
  EXPECT_EQ(Dmask("retrieve --cache " + cache + " --mask " + query, &output), 1);
  EXPECT_NE(output.find("dmask index build --cache"), std::string::npos) << output;
  ASSERT_EQ(Dmask("index build --cache " + cache, &output), 0) << output;
  ASSERT_EQ(Dmask("retrieve --cache " + cache + " --mask " + query + " --json", &output), 0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["hits"][0]["model_id"], "chair/chair.obj");

  // The fine rerank: finer D-masks of the same models, at two distances.
  const std::string near = dir / "near.dmask", far = dir / "far.dmask";
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + near +
                      " --size 32 --azimuth-bins 36 --elevation-bins 10",
                  &output),
            0)
      << output;
  ASSERT_EQ(Dmask("precompute " + library + " --cache " + far +
                      " --size 32 --azimuth-bins 36 --elevation-bins 10 --distance 6",
                  &output),
            0)
      << output;
  ASSERT_EQ(Dmask("retrieve --cache " + cache + " --mask " + query +
                      " --json --top 2 --fine-cache " + near + "," + far,
                  &output),
            0)
      << output;
  const auto fine = nlohmann::json::parse(output);
  ASSERT_GE(fine["fine"].size(), 1u) << fine;
  EXPECT_EQ(fine["models"][0]["model_id"], "chair/chair.obj");
  EXPECT_EQ(fine["fine"][0]["model_id"], "chair/chair.obj");
  // The query is the cache's own D-mask at azimuth bin 2 of 9 (80°) and
  // elevation bin 1 of 5 (30°, between two fine views).
  EXPECT_NEAR(fine["fine"][0]["azimuth_deg"].get<double>(), 80, 10) << fine;
  EXPECT_NEAR(fine["fine"][0]["elevation_deg"].get<double>(), 30, 10) << fine;
  EXPECT_EQ(fine["fine"][0]["distance"], 2.5);
  EXPECT_GT(fine["fine"][0]["iou"].get<double>(), 0.8);
  ASSERT_EQ(
      Dmask("retrieve --cache " + cache + " --mask " + query + " --fine-cache " + near, &output), 0)
      << output;
  EXPECT_NE(output.find("reranked on finer views"), std::string::npos) << output;
  // A fine cache that lacks a model of the index is refused by name.
  const std::string chairs_only = dir / "chairs_only";
  ::mkdir(chairs_only.c_str(), 0755);
  ::mkdir((chairs_only + "/chair").c_str(), 0755);
  testing::WriteObj(testing::MakeSymmetricChair(), chairs_only + "/chair/chair.obj");
  ASSERT_EQ(Dmask("precompute " + chairs_only + " --cache " + dir / "lacking.dmask" +
                      " --size 32 --azimuth-bins 36 --elevation-bins 10",
                  &output),
            0)
      << output;
  EXPECT_EQ(Dmask("retrieve --cache " + cache + " --mask " + query + " --fine-cache " +
                      dir / "lacking.dmask",
                  &output),
            1);
  EXPECT_NE(output.find("table/flat.obj"), std::string::npos) << output;
  testing::WriteFile(dir / "empty.png", "");
  EXPECT_NE(Dmask("retrieve --cache " + cache + " --mask " + dir / "empty.png --exact", &output),
            0);

  // An exemplar gallery: exported masks named by a pix3d.json under a root.
  const std::string pose = R"("rot_mat": [[1,0,0],[0,1,0],[0,0,1]], "trans_mat": [0,0,2])";
  testing::WriteFile(
      dir / "export/pix3d.json",
      R"([{"img": "i0.png", "mask": "chair/chair__chair.obj/azimuth_2_Elevation1.png",)"
      R"( "model": "model/chair/A/model.obj", "category": "chair", )" +
          pose +
          R"(}, {"img": "i1.png", "mask": "table/table__flat.obj/azimuth_2_Elevation1.png",)"
          R"( "model": "model/table/B/model.obj", "category": "table", )" +
          pose + "}]");
  ASSERT_EQ(Dmask("index build --annotations " + dir / "export/pix3d.json" + " --root " +
                      dir / "export" + " --out " + dir / "exemplars.index" + " --json",
                  &output),
            0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["masks"], 2);
  ASSERT_EQ(Dmask("retrieve --index " + dir / "exemplars.index" + " --mask " + query + " --json",
                  &output),
            0)
      << output;
  EXPECT_EQ(nlohmann::json::parse(output)["hits"][0]["model_id"], "model/chair/A/model.obj");
  // That index is not the cache's.
  EXPECT_EQ(Dmask("retrieve --cache " + cache + " --index " + dir / "exemplars.index" + " --mask " +
                      query,
                  &output),
            1);
  EXPECT_NE(output.find("built from another cache"), std::string::npos) << output;
}

}  // namespace
}  // namespace dmask
