#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

namespace prometheus {
class Exposer;
class Registry;
template <typename T>
class Family;
class Counter;
class Histogram;
class Gauge;
}  // namespace prometheus

namespace fcmi::server {

// Figures sampled once a second.
struct MetricSamples {
  double maps = 0;
  double queue_depth = 0;
  double bytes_stored = 0;
  double calls = 0;  // fcmi.v1 calls in progress
};

// Prometheus metrics served on their own address: requests and latencies per RPC and status,
// compute time, and sampled gauges (maps held, compute queue depth, bytes stored, calls in
// progress).
class Metrics {
 public:
  // Throws std::runtime_error if the address cannot be bound.
  Metrics(const std::string& address, std::function<MetricSamples()> sample);
  ~Metrics();
  Metrics(const Metrics&) = delete;
  Metrics& operator=(const Metrics&) = delete;

  void ObserveRpc(const std::string& method, grpc::StatusCode code, double seconds);
  void ObserveCompute(double seconds);
  [[nodiscard]] int port() const;
  // Ends the sampling thread, whose callback reads the server's parts: called before they go.
  // Served metrics stay as last sampled.
  void StopSampling();

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  prometheus::Family<prometheus::Counter>* requests_;
  prometheus::Family<prometheus::Histogram>* latency_;
  prometheus::Histogram* compute_;
  prometheus::Gauge* maps_;
  prometheus::Gauge* queue_;
  prometheus::Gauge* bytes_;
  prometheus::Gauge* calls_;
  std::function<MetricSamples()> sample_;
  std::atomic<bool> stopping_{false};
  std::thread sampler_;
};

}  // namespace fcmi::server
