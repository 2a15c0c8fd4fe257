#include <gtest/gtest.h>

#include "tests/support/test_support.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/parallel.h"
#include "util/strings.h"

namespace dmask {
namespace {

TEST(HashTest, FieldsAreLengthPrefixed) {
  Hasher128 a, b;
  a.UpdateField("ab");
  a.UpdateField("c");
  b.UpdateField("a");
  b.UpdateField("bc");
  EXPECT_NE(a.Finish(), b.Finish());
  EXPECT_EQ(a.Finish().ToHex().size(), 32u);
}

TEST(AtomicFileWriterTest, ReplacesOnlyOnCommit) {
  testing::TempDir dir;
  testing::WriteFile(dir / "f", "old");
  {
    AtomicFileWriter writer;
    ASSERT_TRUE(writer.Open(dir / "f").ok());
    ASSERT_TRUE(writer.Write("new contents").ok());
    EXPECT_EQ(*ReadFile(dir / "f"), "old");  // not yet
  }
  EXPECT_EQ(*ReadFile(dir / "f"), "old");  // abandoned: old file, no temporary left
  std::string listing;
  testing::RunCommand("ls " + dir.path(), &listing);
  EXPECT_EQ(listing, "f\n");
  AtomicFileWriter writer;
  ASSERT_TRUE(writer.Open(dir / "f").ok());
  ASSERT_TRUE(writer.Write("new").ok());
  ASSERT_TRUE(writer.Commit().ok());
  EXPECT_EQ(*ReadFile(dir / "f"), "new");
}

TEST(FileLockTest, OneHolderAtATimeAndReleasedWithTheLock) {
  testing::TempDir dir;
  const std::string path = dir / "x.lock";
  auto first = FileLock::TryAcquire(path, "the first run");
  ASSERT_TRUE(first.ok()) << first.status();
  auto second = FileLock::TryAcquire(path, "the second run");
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_NE(second.status().message().find("the second run"), std::string::npos);
  FileLock moved = std::move(first).value();  // a moved lock is still held
  EXPECT_FALSE(FileLock::TryAcquire(path, "a third run").ok());
  moved = FileLock();  // released
  EXPECT_TRUE(FileLock::TryAcquire(path, "a fourth run").ok());
  auto nowhere = FileLock::TryAcquire(dir / "missing/x.lock", "a run");
  ASSERT_FALSE(nowhere.ok());
  EXPECT_NE(nowhere.status().message().find("missing/x.lock"), std::string::npos);
}

TEST(ReadFileTest, ErrorsNameThePath) {
  testing::TempDir dir;
  auto missing = ReadFile(dir / "nope");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(std::string(missing.status().message()).find("nope"), std::string::npos);
  testing::WriteFile(dir / "big", std::string(100, 'x'));
  EXPECT_EQ(ReadFile(dir / "big", 10).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_FALSE(ReadFile(dir.path()).ok());
}

TEST(Utf8Test, AcceptsValidAndRejectsInvalid) {
  EXPECT_TRUE(IsValidUtf8("plain"));
  EXPECT_TRUE(IsValidUtf8("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80"));
  EXPECT_FALSE(IsValidUtf8("caf\xff"));
  EXPECT_FALSE(IsValidUtf8("\xc3"));          // truncated
  EXPECT_FALSE(IsValidUtf8("\xc0\xaf"));      // overlong
  EXPECT_FALSE(IsValidUtf8("\xed\xa0\x80"));  // surrogate
}

TEST(ParallelForTest, VisitsEveryIndexOnce) {
  std::vector<int> visits(1000, 0);
  ParallelFor(1000, 4, [&](int64_t i, int worker) {
    EXPECT_LT(worker, 4);
    ++visits[static_cast<size_t>(i)];
  });
  EXPECT_EQ(std::count(visits.begin(), visits.end(), 1), 1000);
}

}  // namespace
}  // namespace dmask
