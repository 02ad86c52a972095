// The Python example client, on Debian's grpcio and protobuf, against the real server.
#include <gtest/gtest.h>

#include <string>

#include "../io/test_util.hpp"
#include "server_process.hpp"

namespace fcmi::server {
namespace {

TEST(PythonClient, ExampleRunsAgainstTheRealServer) {
  io::testing::TempDir dir;
  const int port = testing::FreePort();
  testing::ServerProcess server(dir / "data", port);
  ASSERT_TRUE(server.started());
  const io::testing::CommandResult run =
      io::testing::RunCommand("env",
                              {"PYTHONPATH=" FCMI_PYTHON_STUBS, FCMI_PYTHON, FCMI_PYTHON_EXAMPLE,
                               "--server", "127.0.0.1:" + std::to_string(port), "--scans", "12"},
                              dir.path());
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("created python-example: 120 x 120"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("streamed 12 scans, map at version 12"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("\"final_version\": 12"), std::string::npos) << run.out;
}

}  // namespace
}  // namespace fcmi::server
