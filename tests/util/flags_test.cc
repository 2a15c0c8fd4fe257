// Options bound to the variables they set (util/flags.h).

#include "util/flags.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "util/args.h"

namespace dmask {
namespace {

struct Options {
  int jobs = 0;
  double grace = 2.5;
  std::string listen = "127.0.0.1:1";
  bool insecure = false;
  std::vector<std::string> roots;
};

void Bind(Flags* flags, Options* options) {
  flags->Int("jobs", &options->jobs, 0, 64, "threads")
      .Default("all cores")
      .Double("grace", &options->grace, 0, 60, "seconds to let calls finish")
      .String("listen", &options->listen, "HOST:PORT", "where to listen")
      .Switch("insecure", &options->insecure, "allow any address")
      .Custom("root", "D,...", "folders to read", [options](const std::string& text) {
        if (text.empty()) return absl::InvalidArgumentError("--root needs a folder");
        options->roots = {text};
        return absl::OkStatus();
      });
}

absl::StatusOr<Options> Read(const std::vector<std::string>& argv) {
  Options options;
  Flags flags;
  Bind(&flags, &options);
  auto args = Args::Parse(argv, flags.value_options(), flags.flag_options());
  if (!args.ok()) return args.status();
  if (absl::Status status = flags.Read(*args); !status.ok()) return status;
  return options;
}

TEST(FlagsTest, HelpShowsEachDefaultFromTheBoundVariable) {
  Options options;
  options.grace = 7;
  Flags flags;
  Bind(&flags, &options);
  EXPECT_EQ(flags.Help(),
            "  --jobs N             threads (default all cores)\n"
            "  --grace X            seconds to let calls finish (default 7)\n"
            "  --listen HOST:PORT   where to listen (default 127.0.0.1:1)\n"
            "  --insecure           allow any address\n"
            "  --root D,...         folders to read\n");
  EXPECT_EQ(flags.value_options(), (std::set<std::string>{"jobs", "grace", "listen", "root"}));
  EXPECT_EQ(flags.flag_options(), (std::set<std::string>{"insecure"}));
}

TEST(FlagsTest, LongHelpWrapsUnderItsText) {
  std::string value;
  Flags flags;
  flags.String("a-rather-long-option-name", &value, "VALUE",
               std::string(40, 'x') + " " + std::string(40, 'y') + " " + std::string(10, 'z'));
  EXPECT_EQ(flags.Help(), "  --a-rather-long-option-name VALUE  " + std::string(40, 'x') + "\n" +
                              std::string(23, ' ') + std::string(40, 'y') + " " +
                              std::string(10, 'z') + "\n");
}

TEST(FlagsTest, ReadsOnlyWhatIsGiven) {
  auto options = Read({"--jobs", "4", "--insecure", "--root=/data"});
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->jobs, 4);
  EXPECT_EQ(options->grace, 2.5);
  EXPECT_EQ(options->listen, "127.0.0.1:1");
  EXPECT_TRUE(options->insecure);
  EXPECT_EQ(options->roots, std::vector<std::string>{"/data"});
}

TEST(FlagsTest, BadValuesAreUsageErrorsNamingTheOption) {
  for (const auto& [argv, words] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"--jobs", "65"}, "--jobs must be an integer in 0..64, got '65'"},
           {{"--jobs", "two"}, "--jobs must be an integer in 0..64, got 'two'"},
           {{"--grace", "nan"}, "--grace must be a number in 0..60, got 'nan'"},
           {{"--root", ""}, "--root needs a folder"}}) {
    auto options = Read(argv);
    ASSERT_FALSE(options.ok()) << argv[0];
    EXPECT_TRUE(IsUsageError(options.status())) << options.status();
    EXPECT_EQ(options.status().message(), words);
  }
}

TEST(FlagsTest, RequiredOptionsAndListsAreReadByTheirBindings) {
  std::string cache;
  std::vector<std::string> roots = {"kept"};
  Flags flags;
  flags.String("cache", &cache, "FILE", "the cache")
      .Required()
      .List("root", &roots, "D,...", "folders");
  EXPECT_EQ(flags.Help(),
            "  --cache FILE         the cache (required)\n"
            "  --root D,...         folders\n");
  auto none = Args::Parse({"--root", "a"}, flags.value_options(), flags.flag_options());
  ASSERT_TRUE(none.ok());
  const absl::Status missing = flags.Read(*none);
  EXPECT_TRUE(IsUsageError(missing));
  EXPECT_EQ(missing.message(), "--cache is required");
  EXPECT_EQ(roots, std::vector<std::string>{"kept"});  // nothing read before the check
  auto given =
      Args::Parse({"--cache", "c", "--root", "a,,b"}, flags.value_options(), flags.flag_options());
  ASSERT_TRUE(given.ok());
  ASSERT_TRUE(flags.Read(*given).ok());
  EXPECT_EQ(cache, "c");
  EXPECT_EQ(roots, (std::vector<std::string>{"a", "b"}));
}

TEST(FlagsTest, BoundStatesDescribeTheirDefaultsAndRunOnWhatIsGiven) {
  const BoundOptions described = DescribeBound<Options>(Bind);
  EXPECT_NE(described.help.find("seconds to let calls finish (default 2.5)"), std::string::npos)
      << described.help;
  EXPECT_EQ(described.flag_options, (std::set<std::string>{"insecure"}));
  auto args = Args::Parse({"--grace", "4"}, described.value_options, described.flag_options);
  ASSERT_TRUE(args.ok());
  Options seen;
  ASSERT_TRUE(RunBound<Options>(*args, Bind, [&seen](const Args&, Options& options) {
                seen = options;
                return absl::OkStatus();
              }).ok());
  EXPECT_EQ(seen.grace, 4);
  EXPECT_EQ(seen.listen, "127.0.0.1:1");  // a default State's
  auto bad = Args::Parse({"--jobs", "65"}, described.value_options, described.flag_options);
  ASSERT_TRUE(bad.ok());
  bool ran = false;
  const absl::Status refused = RunBound<Options>(*bad, Bind, [&ran](const Args&, Options&) {
    ran = true;
    return absl::OkStatus();
  });
  EXPECT_TRUE(IsUsageError(refused)) << refused;
  EXPECT_FALSE(ran);
}

}  // namespace
}  // namespace dmask
