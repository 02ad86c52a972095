#include "metrics.hpp"

#include <prometheus/counter.h>
#include <prometheus/exposer.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

namespace fcmi::server {

namespace {
const prometheus::Histogram::BucketBoundaries& LatencyBuckets() {
  static const prometheus::Histogram::BucketBoundaries buckets = {
      0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30};
  return buckets;
}
}  // namespace

Metrics::Metrics(const std::string& address, std::function<MetricSamples()> sample)
    : registry_(std::make_shared<prometheus::Registry>()),
      exposer_(std::make_unique<prometheus::Exposer>(address)),
      requests_(&prometheus::BuildCounter()
                     .Name("fcmi_requests_total")
                     .Help("RPCs served, by method and status code")
                     .Register(*registry_)),
      latency_(&prometheus::BuildHistogram()
                    .Name("fcmi_request_seconds")
                    .Help("RPC latency in seconds, by method")
                    .Register(*registry_)),
      compute_(
          &prometheus::BuildHistogram()
               .Name("fcmi_compute_seconds")
               .Help(
                   "Time of each task on the compute thread: passes, requests' jobs, and the quick "
                   "tasks between them")
               .Register(*registry_)
               .Add({}, LatencyBuckets())),
      maps_(&prometheus::BuildGauge()
                 .Name("fcmi_maps")
                 .Help("Maps held")
                 .Register(*registry_)
                 .Add({})),
      queue_(&prometheus::BuildGauge()
                  .Name("fcmi_compute_queue_depth")
                  .Help("Computations waiting for the compute thread")
                  .Register(*registry_)
                  .Add({})),
      bytes_(&prometheus::BuildGauge()
                  .Name("fcmi_store_bytes")
                  .Help("Bytes of the durable store on disk")
                  .Register(*registry_)
                  .Add({})),
      calls_(&prometheus::BuildGauge()
                  .Name("fcmi_calls_in_progress")
                  .Help("fcmi.v1 calls in progress, open streams included (see --max-calls)")
                  .Register(*registry_)
                  .Add({})),
      sample_(std::move(sample)) {
  exposer_->RegisterCollectable(registry_);
  sampler_ = std::thread([this] {
    while (!stopping_) {
      const MetricSamples s = sample_();
      maps_->Set(s.maps);
      queue_->Set(s.queue_depth);
      bytes_->Set(s.bytes_stored);
      calls_->Set(s.calls);
      for (int i = 0; i < 10 && !stopping_; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    }
  });
}

Metrics::~Metrics() { StopSampling(); }

void Metrics::StopSampling() {
  stopping_ = true;
  if (sampler_.joinable()) sampler_.join();
}

void Metrics::ObserveRpc(const std::string& method, grpc::StatusCode code, double seconds) {
  requests_->Add({{"method", method}, {"code", std::to_string(static_cast<int>(code))}})
      .Increment();
  latency_->Add({{"method", method}}, LatencyBuckets()).Observe(seconds);
}

void Metrics::ObserveCompute(double seconds) { compute_->Observe(seconds); }

int Metrics::port() const {
  const auto ports = exposer_->GetListeningPorts();
  return ports.empty() ? 0 : ports.front();
}

}  // namespace fcmi::server
