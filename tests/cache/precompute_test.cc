#include "cache/precompute.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "cache/cache.h"
#include "cache/coverage.h"
#include "cache/export.h"
#include "cache/journal.h"
#include "cache/merge.h"
#include "renderer/mesh_io.h"
#include "tests/support/test_support.h"
#include "util/args.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

PrecomputeOptions SmallOptions() {
  PrecomputeOptions options;
  options.dmask.mask_size = 32;
  options.jobs = 2;
  options.progress = false;
  return options;
}

// A folder library: boxes of several shapes in two categories, one chair,
// and one broken file.
std::string MakeLibrary(const TempDir& dir, int boxes) {
  std::string root = dir / "library";
  ::mkdir(root.c_str(), 0755);
  ::mkdir((root + "/table").c_str(), 0755);
  ::mkdir((root + "/chair").c_str(), 0755);
  for (int i = 0; i < boxes; ++i) {
    testing::WriteObj(testing::MakeBox({1.0f, 0.2f + 0.1f * i, 0.5f}),
                      root + "/table/box" + std::to_string(i) + ".obj");
  }
  testing::WriteObj(testing::MakeSymmetricChair(), root + "/chair/chair.obj");
  testing::WriteFile(root + "/chair/broken.obj", "v 0 0 0\nf 1 1 1\n");
  return root;
}

TEST(PrecomputeTest, RendersTheLibrarySkippingBadModelsWithReasons) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  auto summary = Precompute({library}, dir / "cache.dmask", SmallOptions());
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->models, 4);
  EXPECT_EQ(summary->rendered, 4);
  ASSERT_EQ(summary->skipped.size(), 1u);
  EXPECT_EQ(summary->skipped[0].id, "chair/broken.obj");
  EXPECT_NE(summary->skipped[0].reason.find("no usable triangles"), std::string::npos);
  auto cache = CacheReader::Open(dir / "cache.dmask");
  ASSERT_TRUE(cache.ok());
  EXPECT_TRUE((*cache)->Verify().ok());
  EXPECT_EQ((*cache)->model(*(*cache)->Find("chair/chair.obj")).category, "chair");
  EXPECT_FALSE(FileExists(dir / "cache.dmask.partial"));
}

TEST(PrecomputeTest, RerunReusesUnchangedModelsAndEqualsAFreshRun) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 4);
  ASSERT_TRUE(Precompute({library}, dir / "cache.dmask", SmallOptions()).ok());
  const std::string first = *ReadFile(dir / "cache.dmask");

  auto again = Precompute({library}, dir / "cache.dmask", SmallOptions());
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(again->skipped.size(), 1u);  // chair/broken.obj, every time
  EXPECT_EQ(again->skipped[0].id, "chair/broken.obj");
  EXPECT_EQ(again->reused, 5);
  EXPECT_EQ(again->rendered, 0);
  EXPECT_TRUE(*ReadFile(dir / "cache.dmask") == first);

  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/box2.obj");
  auto changed = Precompute({library}, dir / "cache.dmask", SmallOptions());
  ASSERT_TRUE(changed.ok());
  EXPECT_EQ(changed->rendered, 1);
  EXPECT_EQ(changed->reused, 4);
  ASSERT_TRUE(Precompute({library}, dir / "fresh.dmask", SmallOptions()).ok());
  auto incremental = CacheReader::Open(dir / "cache.dmask");
  auto fresh = CacheReader::Open(dir / "fresh.dmask");
  ASSERT_TRUE(incremental.ok() && fresh.ok());
  EXPECT_EQ((*incremental)->content_hash(), (*fresh)->content_hash());

  // Other render options reuse nothing, and say so.
  PrecomputeOptions other = SmallOptions();
  other.dmask.mask_size = 16;
  auto rerendered = Precompute({library}, dir / "cache.dmask", other);
  ASSERT_TRUE(rerendered.ok());
  EXPECT_EQ(rerendered->reused, 0);
  ASSERT_EQ(rerendered->warnings.size(), 1u);
  // A damaged cache is replaced, with a warning naming it.
  testing::WriteFile(dir / "cache.dmask", "garbage");
  auto replaced = Precompute({library}, dir / "cache.dmask", SmallOptions());
  ASSERT_TRUE(replaced.ok());
  ASSERT_EQ(replaced->warnings.size(), 1u);
  EXPECT_NE(replaced->warnings[0].find("cache.dmask"), std::string::npos) << replaced->warnings[0];
  EXPECT_EQ(replaced->rendered, 5);
}

TEST(PrecomputeTest, ShardsMergeIntoExactlyTheSingleRun) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 8);
  ASSERT_TRUE(Precompute({library}, dir / "single.dmask", SmallOptions()).ok());
  std::vector<std::string> shards;
  int64_t total = 0;
  for (int k = 0; k < 3; ++k) {
    PrecomputeOptions options = SmallOptions();
    options.shard_index = k;
    options.shard_count = 3;
    shards.push_back(dir / ("shard" + std::to_string(k) + ".dmask"));
    auto summary = Precompute({library}, shards.back(), options);
    ASSERT_TRUE(summary.ok()) << summary.status();
    total += summary->models;
  }
  EXPECT_EQ(total, 9);
  ASSERT_TRUE(MergeCaches(shards, dir / "merged.dmask").ok());
  EXPECT_TRUE(*ReadFile(dir / "merged.dmask") == *ReadFile(dir / "single.dmask"));
  // Each shard says what it is a part of; the merged cache is the whole.
  auto shard = CacheReader::Open(shards[1]);
  auto merged = CacheReader::Open(dir / "merged.dmask");
  ASSERT_TRUE(shard.ok() && merged.ok());
  EXPECT_EQ((*shard)->provenance().shard_index, 1);
  EXPECT_EQ((*shard)->provenance().shard_count, 3);
  EXPECT_EQ((*shard)->provenance().library_models, 10);  // the broken model counts
  EXPECT_EQ((*merged)->provenance().shard_count, 1);
  EXPECT_EQ((*merged)->provenance().library_hash, (*shard)->provenance().library_hash);
}

// What merge refuses, with the reason in its message.
void ExpectMergeRefused(const std::vector<std::string>& inputs, const std::string& output,
                        const std::string& words) {
  auto merged = MergeCaches(inputs, output);
  ASSERT_FALSE(merged.ok()) << words;
  EXPECT_NE(merged.status().message().find(words), std::string::npos) << merged.status();
  EXPECT_FALSE(FileExists(output));
}

TEST(PrecomputeTest, MergeRefusesShardsThatDoNotMakeOneWholeLibrary) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 8);
  auto shard = [&](int k, int n, const std::string& name, int mask_size = 32) {
    PrecomputeOptions options = SmallOptions();
    options.shard_index = k;
    options.shard_count = n;
    options.dmask.mask_size = mask_size;
    EXPECT_TRUE(Precompute({library}, dir / name, options).ok()) << name;
    return std::string(dir / name);
  };
  const std::string a = shard(0, 3, "a.dmask"), b = shard(1, 3, "b.dmask"),
                    c = shard(2, 3, "c.dmask");
  const std::string out = dir / "out.dmask";
  ExpectMergeRefused({a, c}, out, "shard 1 of 3 is missing");
  ExpectMergeRefused({a, a, b, c}, out, "shard 0/3 is given twice");
  ExpectMergeRefused({a, b, c, shard(0, 1, "whole.dmask")}, out, "shards of one run share N");
  ExpectMergeRefused({a, b, shard(2, 3, "small.dmask", 16)}, out, "other options");
  // The library changed between the shards' runs: another library.
  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/box2.obj");
  ExpectMergeRefused({a, b, shard(2, 3, "later.dmask")}, out, "another library");
  // A cache that records no shard (written by CacheWriter alone, as before).
  CacheWriter plain(SmallOptions().dmask);
  ASSERT_TRUE(plain.Write(dir / "plain.dmask").ok());
  ExpectMergeRefused({dir / "plain.dmask"}, out, "records no shard");
}

TEST(PrecomputeTest, ASecondRunOnTheSameCacheIsRefusedAndAReaderKeepsItsView) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  const std::string cache = dir / "cache.dmask";
  ASSERT_TRUE(Precompute({library}, cache, SmallOptions()).ok());
  const std::string before = *ReadFile(cache);
  {
    // Another run holds the cache (as a process would, by the same lock).
    auto held = FileLock::TryAcquire(cache + ".lock", "a test's precompute");
    ASSERT_TRUE(held.ok()) << held.status();
    auto refused = Precompute({library}, cache, SmallOptions());
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnavailable);
    EXPECT_NE(refused.status().message().find("another precompute is writing"), std::string::npos)
        << refused.status();
    EXPECT_TRUE(*ReadFile(cache) == before);
    EXPECT_FALSE(FileExists(cache + ".partial"));
  }
  // A reader that opened the cache keeps its whole, consistent view while
  // a run replaces the file.
  auto reader = CacheReader::Open(cache);
  ASSERT_TRUE(reader.ok());
  const Hash128 old_content = (*reader)->content_hash();
  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/new.obj");
  ASSERT_TRUE(Precompute({library}, cache, SmallOptions()).ok());
  EXPECT_TRUE((*reader)->Verify().ok());
  EXPECT_EQ((*reader)->content_hash(), old_content);
  EXPECT_EQ((*reader)->model_count(), 4);
  auto fresh = CacheReader::Open(cache);
  ASSERT_TRUE(fresh.ok());
  EXPECT_EQ((*fresh)->model_count(), 5);
  EXPECT_NE((*fresh)->content_hash(), old_content);
}

TEST(PrecomputeTest, CoverageNamesMissingExtraAndStaleModels) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  ASSERT_TRUE(Precompute({library}, dir / "cache.dmask", SmallOptions()).ok());
  auto listing = [&]() {
    std::vector<std::unique_ptr<Library>> opened;
    opened.push_back(*Library::Open(library, LibraryOptions()));
    return ListLibraries(opened, 2);
  };
  auto cache = CacheReader::Open(dir / "cache.dmask");
  ASSERT_TRUE(cache.ok());
  const LibraryListing now = listing();
  EXPECT_EQ(now.Identity(), (*cache)->provenance().library_hash);
  // The broken model is offered but precompute skipped it.
  Coverage coverage = CompareCoverage(**cache, now);
  EXPECT_EQ(coverage.missing, std::vector<std::string>{"chair/broken.obj"});
  EXPECT_TRUE(coverage.extra.empty() && coverage.stale.empty());

  ::unlink((library + "/chair/broken.obj").c_str());
  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/box1.obj");
  testing::WriteObj(testing::MakeBox({0.5f, 0.5f, 0.5f}), library + "/table/new.obj");
  ::unlink((library + "/table/box2.obj").c_str());
  const LibraryListing changed = listing();
  EXPECT_NE(changed.Identity(), now.Identity());
  coverage = CompareCoverage(**cache, changed);
  EXPECT_EQ(coverage.missing, std::vector<std::string>{"table/new.obj"});
  EXPECT_EQ(coverage.extra, std::vector<std::string>{"table/box2.obj"});
  EXPECT_EQ(coverage.stale, std::vector<std::string>{"table/box1.obj"});
  EXPECT_FALSE(coverage.exact());
}

// Faults injected into the importer processes (renderer/mesh_io.h). Their
// workers are forked with the hook of the moment and reused only for the
// same memory limit, so each test below uses a limit of its own.
std::string* kill_marker = nullptr;  // the first import that removes it is killed
void KillOnce(const std::string&) {
  if (kill_marker != nullptr && ::unlink(kill_marker->c_str()) == 0) ::raise(SIGKILL);
}
void KillBox1(const std::string& display) {
  if (display.find("box1") != std::string::npos) ::raise(SIGKILL);
}

PrecomputeOptions FaultOptions(uint64_t limit_tag) {
  PrecomputeOptions options = SmallOptions();
  options.library.import.memory_limit_bytes = (uint64_t{8} << 30) + limit_tag;
  options.retry_backoff_seconds = 0.01;
  return options;
}

TEST(PrecomputeTest, AnImporterKilledOnceIsTriedAgainAndItsModelRendered) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  std::string marker = dir / "kill-once";
  testing::WriteFile(marker, "");
  kill_marker = &marker;
  internal::importer_fault_for_testing = KillOnce;
  auto summary = Precompute({library}, dir / "cache.dmask", FaultOptions(1));
  internal::importer_fault_for_testing = nullptr;
  kill_marker = nullptr;
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_FALSE(FileExists(marker));  // one import was killed
  EXPECT_EQ(summary->retries, 1);
  EXPECT_EQ(summary->rendered, 4);
  ASSERT_EQ(summary->skipped.size(), 1u);  // only the broken file: the model's doing
  EXPECT_EQ(summary->skipped[0].id, "chair/broken.obj");
}

TEST(PrecomputeTest, AnImporterKilledEveryTimeFailsTheRunAndKeepsTheFinishedModels) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  const std::string cache = dir / "cache.dmask";
  internal::importer_fault_for_testing = KillBox1;
  auto lost = Precompute({library}, cache, FaultOptions(2));
  internal::importer_fault_for_testing = nullptr;
  ASSERT_FALSE(lost.ok());
  EXPECT_EQ(lost.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(ExitStatus(lost.status()), kExitTryAgain);
  const std::string message(lost.status().message());
  EXPECT_NE(message.find("table/box1.obj"), std::string::npos) << message;
  EXPECT_NE(message.find("killed"), std::string::npos) << message;
  EXPECT_NE(message.find("on each of 3 tries"), std::string::npos) << message;
  EXPECT_FALSE(FileExists(cache));  // never a cache short of a model
  EXPECT_TRUE(FileExists(cache + ".partial"));
  // The scheduler's retry, on a machine that works: only the lost model renders.
  auto again = Precompute({library}, cache, FaultOptions(3));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->rendered, 1);
  EXPECT_EQ(again->reused, 3);
  EXPECT_EQ(again->models, 4);
}

// Makes `folder` read-only for this process, even as root (chattr +i where
// the file system has it; plain permissions otherwise), until destroyed.
class ReadOnlyFolder {
 public:
  explicit ReadOnlyFolder(std::string folder) : folder_(std::move(folder)) {
    std::string output;
    immutable_ = testing::RunCommand("chattr +i '" + folder_ + "'", &output) == 0;
    if (!immutable_) ::chmod(folder_.c_str(), 0555);
    read_only_ = ::access(folder_.c_str(), W_OK) != 0 || immutable_;
  }
  ~ReadOnlyFolder() {
    std::string output;
    if (immutable_) testing::RunCommand("chattr -i '" + folder_ + "'", &output);
    ::chmod(folder_.c_str(), 0755);
  }
  bool read_only() const { return read_only_; }

 private:
  std::string folder_;
  bool immutable_ = false, read_only_ = false;
};

TEST(PrecomputeTest, AReadOnlyOutputFolderFailsTheRunNamingTheFileAndKeepsTheCache) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  const std::string folder = dir / "out";
  ::mkdir(folder.c_str(), 0755);
  const std::string cache = folder + "/cache.dmask";
  ASSERT_TRUE(Precompute({library}, cache, SmallOptions()).ok());
  const std::string before = *ReadFile(cache);
  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/new.obj");
  ReadOnlyFolder read_only(folder);
  if (!read_only.read_only()) GTEST_SKIP() << "cannot make a folder read-only here";
  auto refused = Precompute({library}, cache, SmallOptions());
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find(folder), std::string::npos) << refused.status();
  EXPECT_EQ(ExitStatus(refused.status()), 1);
  EXPECT_TRUE(*ReadFile(cache) == before);
  // Nor is a fresh cache written into a folder that cannot take it.
  const std::string other = folder + "/other.dmask";
  auto fresh = Precompute({library}, other, SmallOptions());
  ASSERT_FALSE(fresh.ok());
  EXPECT_NE(fresh.status().message().find(other), std::string::npos) << fresh.status();
  EXPECT_FALSE(FileExists(other));
}

TEST(PrecomputeTest, AnImportOverTheMemoryCapIsTheModelsDoingAndSkipped) {
  TempDir dir;
  const std::string library = dir / "big";
  ::mkdir(library.c_str(), 0755);
  ::mkdir((library + "/misc").c_str(), 0755);
  testing::WriteGridPly(library + "/misc/dense.ply", 1000);  // 2M triangles
  testing::WriteObj(testing::MakeBox({1, 1, 1}), library + "/misc/box.obj");
  PrecomputeOptions options = FaultOptions(5);
  options.library.import.memory_limit_bytes = uint64_t{64} << 20;  // the least it takes
  auto summary = Precompute({library}, dir / "cache.dmask", options);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->retries, 0);  // the same every time: not tried again
  ASSERT_EQ(summary->skipped.size(), 1u);
  EXPECT_EQ(summary->skipped[0].id, "misc/dense.ply");
  EXPECT_NE(summary->skipped[0].reason.find("dense.ply"), std::string::npos)
      << summary->skipped[0].reason;  // "cannot import '...dense.ply': std::bad_alloc"
  EXPECT_EQ(summary->models, 1);
}

TEST(PrecomputeTest, StrictFailsOnASkippedModelAfterWritingTheRest) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 2);
  PrecomputeOptions options = SmallOptions();
  options.strict = true;
  auto strict = Precompute({library}, dir / "cache.dmask", options);
  ASSERT_FALSE(strict.ok());
  EXPECT_NE(strict.status().message().find("chair/broken.obj"), std::string::npos)
      << strict.status();
  EXPECT_EQ(ExitStatus(strict.status()), 1);
  auto cache = CacheReader::Open(dir / "cache.dmask");
  ASSERT_TRUE(cache.ok());
  EXPECT_EQ((*cache)->model_count(), 3);
}

TEST(PrecomputeTest, AFullDiskFailsTheRunAndKeepsTheOldCacheAndTheJournal) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 3);
  const std::string cache = dir / "cache.dmask";
  ASSERT_TRUE(Precompute({library}, cache, SmallOptions()).ok());
  const std::string before = *ReadFile(cache);
  testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/new.obj");
  // A child whose files may not grow past what the journal needs, but the
  // new cache does: writing it fails as on a full disk (EFBIG, not ENOSPC).
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit size{before.size() / 2, before.size() / 2};
    ::setrlimit(RLIMIT_FSIZE, &size);
    // Importers of its own (another memory limit): the parent's stay unshared.
    auto full = Precompute({library}, cache, FaultOptions(4));
    const bool named =
        !full.ok() && std::string(full.status().message()).find(cache) != std::string::npos;
    _exit(named ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the run did not fail naming the cache";
  EXPECT_TRUE(*ReadFile(cache) == before);
  ASSERT_TRUE(FileExists(cache + ".partial"));
  auto again = Precompute({library}, cache, SmallOptions());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->rendered, 0);  // the new model waited in the journal
  EXPECT_EQ(again->models, 5);
}

TEST(PrecomputeTest, AKilledRunLeavesTheOldCacheAndKeepsItsFinishedWork) {
  TempDir dir;
  const std::string library = dir / "spheres";
  ::mkdir(library.c_str(), 0755);
  ::mkdir((library + "/misc").c_str(), 0755);
  const TriangleMesh sphere = testing::MakeIcosphere(6);  // 82k triangles
  for (int i = 0; i < 24; ++i) {
    TriangleMesh stretched = sphere;
    for (auto& vertex : stretched.vertices) vertex.x() *= 1.0f + 0.05f * i;
    testing::WriteObj(stretched, library + "/misc/s" + std::to_string(i) + ".obj");
  }
  const std::string cache = dir / "cache.dmask";
  // The previous cache: one small model.
  testing::WriteObj(testing::MakeBox({1, 1, 1}), dir / "box.obj");
  std::string output;
  const std::string binary = testing::DmaskBinary();
  ASSERT_EQ(
      testing::RunCommand(
          binary + " precompute " + dir / "box.obj" + " --cache " + cache + " --size 64", &output),
      0)
      << output;
  const std::string before = *ReadFile(cache);

  // Kill runs at different points: early, then each time right after the
  // journal has gained a whole record (a model finished). Its size alone
  // would not do: a record can reach the file in more than one write, and a
  // kill between them leaves a torn record that the next run rightly ignores.
  DMaskOptions run_options;
  run_options.mask_size = 64;  // as --size 64
  auto journal_records = [&cache, &run_options]() {
    return ReadJournal(cache + ".partial", run_options).size();
  };
  for (int attempt = 0; attempt < 3; ++attempt) {
    const size_t records_before = journal_records();
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::execl(binary.c_str(), binary.c_str(), "precompute", library.c_str(), "--cache",
              cache.c_str(), "--size", "64", "--jobs", "2", static_cast<char*>(nullptr));
      _exit(127);
    }
    if (attempt == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    } else {
      const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      while (journal_records() <= records_before && std::chrono::steady_clock::now() < give_up) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it was killed; make it longer";
    EXPECT_TRUE(*ReadFile(cache) == before) << "attempt " << attempt;
  }
  ASSERT_TRUE(FileExists(cache + ".partial"));
  ASSERT_EQ(
      testing::RunCommand(
          binary + " precompute " + library + " --cache " + cache + " --size 64 --json", &output),
      0)
      << output;
  EXPECT_EQ(output.find("\"reused\": 0,"), std::string::npos) << output;
  EXPECT_FALSE(FileExists(cache + ".partial"));
  ASSERT_EQ(testing::RunCommand(binary + " verify --cache " + cache, &output), 0) << output;
}

TEST(PrecomputeTest, RendersTheShippedCc0Assets) {
  TempDir dir;
  auto summary = Precompute({"assets/models"}, dir / "assets.dmask", SmallOptions());
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->models, 2);
  EXPECT_TRUE(summary->skipped.empty());
  auto cache = CacheReader::Open(dir / "assets.dmask");
  ASSERT_TRUE(cache.ok());
  const auto chair = (*cache)->Find("chair/chair2.obj");
  ASSERT_TRUE(chair.has_value());
  EXPECT_EQ((*cache)->model(*chair).category, "chair");
  auto mask = (*cache)->Mask(*chair, 0);
  ASSERT_TRUE(mask.ok());
  int set = 0;
  for (size_t i = 0; i < (*cache)->options().mask_bytes(); ++i)
    set += __builtin_popcount((*mask)[i]);
  EXPECT_GT(set, 32 * 32 / 10);
}

TEST(PrecomputeTest, AssimpTestModelsRenderAroundTheBrokenOnes) {
  // A folder library of linked assimp-testmodels folders, broken files and all.
  TempDir dir;
  const std::string library = dir / "models";
  ::mkdir(library.c_str(), 0755);
  for (const char* format : {"OBJ", "PLY", "STL", "OFF", "invalid"}) {
    ASSERT_EQ(::symlink((std::string("/usr/share/assimp/models/") + format).c_str(),
                        (library + "/" + format).c_str()),
              0);
  }
  PrecomputeOptions options = SmallOptions();
  options.library.import.timeout_seconds = 10;
  auto summary = Precompute({library}, dir / "cache.dmask", options);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_GT(summary->rendered, 30);
  EXPECT_GT(summary->skipped.size(), 5u);
  for (const SkippedModel& skipped : summary->skipped) {
    EXPECT_FALSE(skipped.reason.empty()) << skipped.id;
  }
  auto cache = CacheReader::Open(dir / "cache.dmask");
  ASSERT_TRUE(cache.ok());
  EXPECT_TRUE((*cache)->Verify().ok());
  EXPECT_TRUE((*cache)->Find("PLY/Wuson.ply").has_value());
}

TEST(PrecomputeTest, RendersARealCatalog) {
  // KatorLegaz: the smallest SweetHome3D catalog with Pix3D-category models.
  const std::string catalog = "/usr/share/sweethome3d/furniture/KatorLegaz.sh3f";
  ASSERT_TRUE(FileExists(catalog)) << "sweethome3d-furniture is not installed";
  TempDir dir;
  auto summary = Precompute({catalog}, dir / "kator.dmask", SmallOptions());
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->models, 15);
  EXPECT_TRUE(summary->skipped.empty());
  EXPECT_EQ(summary->left_out.size(), 75u);  // lamps, plants, ... listed with reasons
  auto cache = CacheReader::Open(dir / "kator.dmask");
  ASSERT_TRUE(cache.ok());
  EXPECT_TRUE((*cache)->Verify().ok());
}

TEST(ExportTest, WritesThePaperLayout) {
  TempDir dir;
  const std::string library = MakeLibrary(dir, 1);
  ASSERT_TRUE(Precompute({library}, dir / "cache.dmask", SmallOptions()).ok());
  auto cache = CacheReader::Open(dir / "cache.dmask");
  ASSERT_TRUE(cache.ok());
  auto files = ExportPngs(**cache, dir / "export");
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_EQ(*files, 2 * 45);
  EXPECT_TRUE(FileExists(dir / "export/chair/chair__chair.obj/azimuth_0_Elevation0.png"));
  EXPECT_TRUE(FileExists(dir / "export/table/table__box0.obj/azimuth_8_Elevation4.png"));
  EXPECT_FALSE(FileExists(dir / "export/table/table__box0.obj/azimuth_9_Elevation0.png"));
}

TEST(PrecomputeOptionsTest, RejectsBadShards) {
  PrecomputeOptions options;
  options.shard_index = 3;
  options.shard_count = 3;
  EXPECT_FALSE(options.Check().ok());
  options.shard_index = 0;
  EXPECT_TRUE(options.Check().ok());
  EXPECT_NE(ShardOf("a", 7), ShardOf("b", 7) + 100);  // defined for any id
}

}  // namespace
}  // namespace dmask
