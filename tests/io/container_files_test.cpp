// The container files, checked for what the deployment relies on. No Docker engine runs where
// the tests run, so this reads the files; building and running the image is done by
// docker/build.sh and `docker compose` where an engine is available.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <string>

#include "test_util.hpp"

namespace fcmi::io {
namespace {

const std::filesystem::path kDocker = std::filesystem::path(FCMI_MAPS_DIR) / ".." / ".." / "docker";

TEST(ContainerFiles, DockerfileIsMultiStageNonRootWithAVolumeAndAHealthCheck) {
  const std::string file = testing::ReadFile(kDocker / "Dockerfile");
  for (const char* line : {"FROM debian:bookworm-slim AS build", "\nFROM debian:bookworm-slim\n",
                           "\nUSER fcmi\n", "\nVOLUME /data\n", "\nEXPOSE 50051 50052 9090\n",
                           "CMD [\"fcmi\", \"health\", \"--server\", \"127.0.0.1:50052\"",
                           "FCMI_HEALTH_LISTEN=0.0.0.0:50052", "ENTRYPOINT [\"fcmi-server\"]",
                           "--target fcmi fcmi-server", "/usr/local/bin/"}) {
    EXPECT_NE(file.find(line), std::string::npos) << line;
  }
}

TEST(ContainerFiles, ComposeRunsTheServerOnANamedVolumeAndAOneShotClient) {
  const YAML::Node compose = YAML::LoadFile((kDocker / "compose.yaml").string());
  const YAML::Node server = compose["services"]["fcmi"];
  ASSERT_TRUE(server);
  EXPECT_EQ(server["volumes"][0].as<std::string>(), "fcmi-data:/data");
  // The host side is a variable, on loopback by default; the container side fixed.
  EXPECT_EQ(server["ports"][0].as<std::string>(), "${FCMI_GRPC_PORT:-127.0.0.1:50051}:50051");
  EXPECT_EQ(server["ports"][1].as<std::string>(), "${FCMI_METRICS_PORT:-127.0.0.1:9090}:9090");
  const YAML::Node demo = compose["services"]["demo"];
  ASSERT_TRUE(demo);
  EXPECT_EQ(demo["depends_on"]["fcmi"]["condition"].as<std::string>(), "service_healthy");
  EXPECT_NE(demo["command"][0].as<std::string>().find("fcmi viewpoints"), std::string::npos);
  EXPECT_TRUE(compose["volumes"]["fcmi-data"].IsDefined());
}

TEST(ContainerFiles, KubernetesStatefulSetWithAVolumeClaimAndGrpcProbes) {
  const YAML::Node set = YAML::LoadFile((kDocker / "k8s" / "statefulset.yaml").string());
  EXPECT_EQ(set["kind"].as<std::string>(), "StatefulSet");
  const YAML::Node container = set["spec"]["template"]["spec"]["containers"][0];
  // Kubelet's gRPC probes speak neither TLS nor tokens: they use the health-only port.
  for (const char* probe : {"livenessProbe", "readinessProbe", "startupProbe"}) {
    EXPECT_EQ(container[probe]["grpc"]["port"].as<int>(), 50052) << probe;
  }
  bool health_listener = false;
  for (const YAML::Node& variable : container["env"]) {
    health_listener |= variable["name"].as<std::string>() == "FCMI_HEALTH_LISTEN" &&
                       variable["value"].as<std::string>() == "0.0.0.0:50052";
  }
  EXPECT_TRUE(health_listener);
  EXPECT_EQ(set["spec"]["volumeClaimTemplates"][0]["metadata"]["name"].as<std::string>(), "data");
  EXPECT_EQ(container["volumeMounts"][0]["mountPath"].as<std::string>(), "/data");
  const YAML::Node service = YAML::LoadFile((kDocker / "k8s" / "service.yaml").string());
  EXPECT_EQ(service["kind"].as<std::string>(), "Service");
  EXPECT_EQ(service["spec"]["ports"][0]["port"].as<int>(), 50051);
  // The Service the StatefulSet names is headless, so that its pod gets a stable DNS name.
  const YAML::Node pods = YAML::LoadFile((kDocker / "k8s" / "pods-service.yaml").string());
  EXPECT_EQ(pods["metadata"]["name"].as<std::string>(),
            set["spec"]["serviceName"].as<std::string>());
  EXPECT_EQ(pods["spec"]["clusterIP"].as<std::string>(), "None");
}

}  // namespace
}  // namespace fcmi::io
