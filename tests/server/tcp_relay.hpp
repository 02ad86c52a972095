#pragma once

// A TCP relay on 127.0.0.1 that forwards one client's bytes to a server and back, and can go
// silent as a vanished peer does: it stops forwarding in both directions but keeps both
// sockets open, so neither end sees the connection close.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <stdexcept>
#include <thread>

namespace fcmi::server::testing {

class TcpRelay {
 public:
  explicit TcpRelay(int server_port) : server_port_(server_port) {
    listener_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address = Loopback(0);
    socklen_t length = sizeof(address);
    if (listener_ < 0 || bind(listener_, Raw(address), sizeof(address)) != 0 ||
        listen(listener_, 1) != 0 || getsockname(listener_, Raw(address), &length) != 0) {
      throw std::runtime_error("cannot start the relay");
    }
    port_ = ntohs(address.sin_port);
    thread_ = std::jthread([this](const std::stop_token& stop) { Run(stop); });
  }
  ~TcpRelay() {
    thread_.request_stop();
    thread_.join();
    for (const int fd : {listener_, client_, server_}) {
      if (fd >= 0) close(fd);
    }
  }
  TcpRelay(const TcpRelay&) = delete;
  TcpRelay& operator=(const TcpRelay&) = delete;

  [[nodiscard]] int port() const { return port_; }
  // From now on nothing passes, in either direction.
  void GoSilent() { silent_ = true; }

 private:
  static sockaddr_in Loopback(int port) {
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return address;
  }
  static sockaddr* Raw(sockaddr_in& address) { return reinterpret_cast<sockaddr*>(&address); }

  void Run(const std::stop_token& stop) {
    while (!stop.stop_requested()) {
      if (client_ < 0) {
        pollfd waiting{listener_, POLLIN, 0};
        if (poll(&waiting, 1, 20) <= 0) continue;
        client_ = accept(listener_, nullptr, nullptr);
        server_ = socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in address = Loopback(server_port_);
        if (connect(server_, Raw(address), sizeof(address)) != 0) return;
        continue;
      }
      if (silent_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        continue;
      }
      std::array<pollfd, 2> ends{{{client_, POLLIN, 0}, {server_, POLLIN, 0}}};
      if (poll(ends.data(), ends.size(), 20) <= 0) continue;
      if (!Forward(ends[0], server_) || !Forward(ends[1], client_)) return;
    }
  }

  // Passes on what `from` has to read; false once it has closed.
  static bool Forward(const pollfd& from, int to) {
    if ((from.revents & (POLLIN | POLLHUP | POLLERR)) == 0) return true;
    std::array<char, 65536> buffer{};
    const ssize_t n = read(from.fd, buffer.data(), buffer.size());
    if (n <= 0) return false;
    for (ssize_t sent = 0; sent < n;) {
      // Not write(): a peer that has closed would raise SIGPIPE and end the test binary.
      const ssize_t m =
          send(to, buffer.data() + sent, static_cast<std::size_t>(n - sent), MSG_NOSIGNAL);
      if (m <= 0) return false;
      sent += m;
    }
    return true;
  }

  int server_port_;
  int port_ = 0;
  int listener_ = -1;
  int client_ = -1;
  int server_ = -1;
  std::atomic<bool> silent_{false};
  std::jthread thread_;
};

}  // namespace fcmi::server::testing
