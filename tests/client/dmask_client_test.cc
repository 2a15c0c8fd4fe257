// The client library and dmask-client without a server: option checks,
// connection failures, and the command line's usage errors. Calls against a
// real server are in tests/server.

#include "client/dmask_client.h"

#include <gtest/gtest.h>

#include <string>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::RunCommand;

TEST(ClientOptionsTest, AreCheckedNamingWhatIsWrong) {
  EXPECT_TRUE(ClientOptions().Check().ok());
  auto check = [](auto change) {
    ClientOptions options;
    change(options);
    return std::string(options.Check().message());
  };
  EXPECT_EQ(check([](ClientOptions& o) { o.server.clear(); }), "no server address");
  EXPECT_NE(check([](ClientOptions& o) { o.deadline_seconds = 0; }).find("deadline"),
            std::string::npos);
  EXPECT_NE(check([](ClientOptions& o) { o.retries = -1; }).find("retries"), std::string::npos);
  EXPECT_NE(check([](ClientOptions& o) { o.tls_cert_file = "c.pem"; }).find("key"),
            std::string::npos);
  EXPECT_NE(check([](ClientOptions& o) {
              o.tls_cert_file = "c.pem";
              o.tls_key_file = "k.pem";
            }).find("CA"),
            std::string::npos);
}

TEST(DMaskClientTest, AMissingCertificateFileIsNamed) {
  ClientOptions options;
  options.tls_ca_file = "/nonexistent/ca.pem";
  auto client = DMaskClient::Connect(options);
  ASSERT_FALSE(client.ok());
  EXPECT_NE(client.status().message().find("/nonexistent/ca.pem"), std::string::npos)
      << client.status();
}

TEST(DMaskClientTest, NoServerIsUnavailableWithinTheDeadline) {
  ClientOptions options;
  options.server = "127.0.0.1:1";  // nothing listens on port 1
  options.deadline_seconds = 2;
  auto client = DMaskClient::Connect(options);
  ASSERT_TRUE(client.ok()) << client.status();  // channels connect lazily
  auto info = (*client)->GetServerInfo();
  ASSERT_FALSE(info.ok());
  EXPECT_TRUE(info.status().code() == absl::StatusCode::kUnavailable ||
              info.status().code() == absl::StatusCode::kDeadlineExceeded)
      << info.status();
}

TEST(DmaskClientCliTest, HelpAndUsageErrorsNeedNoServer) {
  const std::string client = std::string(DMASK_CLIENT_BINARY);
  std::string output;
  EXPECT_EQ(RunCommand(client + " --help", &output), 0) << output;
  EXPECT_EQ(output.rfind("usage: dmask-client [--server ADDR]", 0), 0) << output;
  EXPECT_NE(output.find("retrieve --mask PNG"), std::string::npos) << output;
  EXPECT_NE(output.find("--deadline S"), std::string::npos) << output;
  // A subcommand's help: its options, from their bindings, and the connection's.
  EXPECT_EQ(RunCommand(client + " pose --help", &output), 0) << output;
  EXPECT_NE(output.find("--picture PNG"), std::string::npos) << output;
  EXPECT_NE(output.find("--server ADDR"), std::string::npos) << output;

  EXPECT_EQ(RunCommand(client, &output), 2) << output;
  EXPECT_NE(output.find("usage: dmask-client"), std::string::npos) << output;
  // Refused before connecting: nothing listens on port 1.
  EXPECT_EQ(RunCommand(client + " --server 127.0.0.1:1 frobnicate", &output), 2) << output;
  EXPECT_NE(output.find("unknown subcommand 'frobnicate'"), std::string::npos) << output;
  EXPECT_EQ(RunCommand(client + " --colour red info", &output), 2) << output;
  EXPECT_NE(output.find("--colour"), std::string::npos) << output;
  // Another subcommand's option, a missing required one, a bad value.
  EXPECT_EQ(RunCommand(client + " --server 127.0.0.1:1 info --mask m.png", &output), 2) << output;
  EXPECT_NE(output.find("--mask"), std::string::npos) << output;
  EXPECT_EQ(RunCommand(client + " --server 127.0.0.1:1 retrieve", &output), 2) << output;
  EXPECT_NE(output.find("--mask is required"), std::string::npos) << output;
  EXPECT_EQ(RunCommand(client + " --server 127.0.0.1:1 retrieve --mask m.png --top 0", &output), 2)
      << output;
  EXPECT_NE(output.find("--top must be an integer in 1..1000"), std::string::npos) << output;
  EXPECT_EQ(RunCommand(client + " --server 127.0.0.1:1 pose --mask m.png --box 1,2,3", &output), 2)
      << output;
  EXPECT_NE(output.find("--box: expected X,Y,W,H"), std::string::npos) << output;
}

TEST(DmaskClientCliTest, NoServerExitsOneNamingTheFailure) {
  std::string output;
  EXPECT_EQ(RunCommand(std::string(DMASK_CLIENT_BINARY) + " --server 127.0.0.1:1 --deadline 2 info",
                       &output),
            1)
      << output;
  EXPECT_EQ(output.rfind("dmask-client: ", 0), 0) << output;
}

}  // namespace
}  // namespace dmask
