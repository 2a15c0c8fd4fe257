// pose_server_fixture DIR: builds the pose server tests' folder at DIR
// (tests/server/pose_server_fixture.h), replacing what was there.

#include <cstdio>
#include <filesystem>
#include <string>

#include "tests/server/pose_server_fixture.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  std::filesystem::remove_all(dir);
  const absl::Status built = dmask::testing::BuildPoseServerFixture(dir);
  if (!built.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[0], std::string(built.message()).c_str());
    return 1;
  }
  return 0;
}
