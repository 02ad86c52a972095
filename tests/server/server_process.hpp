#pragma once

// The real fcmi-server binary as a child process on 127.0.0.1, for end-to-end tests.

#include <grpcpp/grpcpp.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "fcmi/v1/fcmi.grpc.pb.h"

namespace fcmi::server::testing {

namespace fs = std::filesystem;
inline const fs::path kServer = fs::path(FCMI_BIN_DIR) / "fcmi-server";

inline int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address));
  socklen_t length = sizeof(address);
  getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  close(fd);
  return ntohs(address.sin_port);
}

// One run of the server binary.
class ServerProcess {
 public:
  // `launcher`: a command that execs the rest of its arguments in the same process (nsenter,
  // for a private mount of the data directory), or empty.
  ServerProcess(const fs::path& data_dir, int port, const std::vector<std::string>& extra = {},
                const std::vector<std::string>& launcher = {}) {
    pid_ = fork();
    if (pid_ == 0) {
      const std::string listen = "127.0.0.1:" + std::to_string(port);
      std::vector<std::string> args = launcher;
      for (const std::string& a :
           {kServer.string(), std::string("--listen"), listen, std::string("--data-dir"),
            data_dir.string(), std::string("--threads"), std::string("2"),
            std::string("--log-level"), std::string("warn")}) {
        args.push_back(a);
      }
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execvp(argv[0], argv.data());
      _exit(127);
    }
    // Retry the connection every few milliseconds, so that the wait measures the server.
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 10);
    args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 10);
    args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 50);
    channel_ = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port),
                                         grpc::InsecureChannelCredentials(), args);
    started_ =
        channel_->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(30));
    stub_ = v1::Fcmi::NewStub(channel_);
  }
  ~ServerProcess() {
    if (pid_ > 0) Signal(SIGKILL);
  }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  [[nodiscard]] bool started() const { return started_; }
  [[nodiscard]] pid_t pid() const { return pid_; }
  v1::Fcmi::Stub& stub() { return *stub_; }
  // Sends a signal and waits for the process; returns its wait status.
  int Signal(int signal) {
    kill(pid_, signal);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }

 private:
  pid_t pid_ = -1;
  bool started_ = false;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Fcmi::Stub> stub_;
};

}  // namespace fcmi::server::testing
