// The Python example client, on Debian's grpcio and protobuf, against the real server.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "../io/test_util.hpp"
#include "server_process.hpp"

namespace fcmi::server {
namespace {

io::testing::CommandResult RunExample(const io::testing::TempDir& dir, int port,
                                      std::vector<std::string> extra) {
  std::vector<std::string> args = {"PYTHONPATH=" FCMI_PYTHON_STUBS, FCMI_PYTHON,
                                   FCMI_PYTHON_EXAMPLE, "--server",
                                   "127.0.0.1:" + std::to_string(port)};
  args.insert(args.end(), extra.begin(), extra.end());
  return io::testing::RunCommand("env", args, dir.path());
}

TEST(PythonClient, ExampleRunsAgainstTheRealServer) {
  io::testing::TempDir dir;
  const int port = testing::FreePort();
  testing::ServerProcess server(dir / "data", port);
  ASSERT_TRUE(server.started());
  const io::testing::CommandResult run = RunExample(dir, port, {"--scans", "12"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("created python-example: 120 x 120"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("streamed 12 scans, map at version 12"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("\"final_version\": 12"), std::string::npos) << run.out;
  // It deletes its map, so it runs again; a map it kept makes the next run fail in one line.
  const io::testing::CommandResult kept = RunExample(dir, port, {"--scans", "2", "--keep"});
  ASSERT_EQ(kept.status, 0) << kept.out << kept.err;
  const io::testing::CommandResult taken = RunExample(dir, port, {"--scans", "2"});
  EXPECT_EQ(taken.status, 1) << taken.out << taken.err;
  EXPECT_EQ(taken.err.rfind("fcmi_example: error: ALREADY_EXISTS", 0), 0U) << taken.err;
  EXPECT_NE(taken.err.find("fcmi delete python-example"), std::string::npos) << taken.err;
}

}  // namespace
}  // namespace fcmi::server
