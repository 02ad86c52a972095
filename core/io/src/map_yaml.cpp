#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>
#include <string>
#include <system_error>

#include "fcmi/io/map_io.hpp"
#include "files.hpp"

namespace fcmi::io {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void Fail(const fs::path& path, const std::string& problem) {
  detail::FailMap(path, problem);
}

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

YAML::Node LoadDocument(const fs::path& path) {
  if (const std::optional<std::string> problem = detail::UnreadableFileProblem(path)) {
    Fail(path, *problem);
  }
  try {
    YAML::Node root = YAML::LoadFile(path.string());
    if (!root.IsMap()) {
      Fail(path, "not a map_server YAML file (expected keys such as 'image' and 'resolution')");
    }
    return root;
  } catch (const YAML::BadFile&) {
    Fail(path, "cannot open for reading");
  } catch (const YAML::ParserException& e) {
    Fail(path, "invalid YAML at line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  } catch (const YAML::Exception& e) {
    Fail(path, "invalid YAML: " + e.msg);
  }
}

YAML::Node Require(const YAML::Node& root, const char* key, const fs::path& path) {
  YAML::Node node = root[key];
  if (!node.IsDefined() || node.IsNull()) {
    Fail(path, std::string("missing key '") + key + "'");
  }
  return node;
}

double Number(const YAML::Node& node, const std::string& key, const fs::path& path) {
  double value = 0.0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, value) || !std::isfinite(value)) {
    Fail(path, "'" + key + "' must be a finite number");
  }
  return value;
}

double Threshold(const YAML::Node& root, const char* key, double fallback, const fs::path& path) {
  const YAML::Node node = root[key];
  if (!node.IsDefined() || node.IsNull()) {
    return fallback;
  }
  const double value = Number(node, key, path);
  if (value < 0.0 || value > 1.0) {
    Fail(path, std::string("'") + key + "' must be in [0, 1], got " + node.Scalar());
  }
  return value;
}

fs::path ImagePath(const YAML::Node& root, const fs::path& path) {
  const YAML::Node node = Require(root, "image", path);
  if (!node.IsScalar() || node.Scalar().empty()) {
    Fail(path, "'image' must be a file name");
  }
  const fs::path image(node.Scalar());
  return image.is_absolute() ? image : path.parent_path() / image;
}

Origin ParseOrigin(const YAML::Node& root, const fs::path& path) {
  const YAML::Node node = Require(root, "origin", path);
  if (!node.IsSequence() || node.size() != 3) {
    Fail(path, "'origin' must be a list [x, y, yaw]");
  }
  return {Number(node[0], "origin[0]", path), Number(node[1], "origin[1]", path),
          Number(node[2], "origin[2]", path)};
}

bool ParseNegate(const YAML::Node& root, const fs::path& path) {
  const YAML::Node node = root["negate"];
  if (!node.IsDefined() || node.IsNull()) {
    return false;
  }
  const std::string text = node.IsScalar() ? Lower(node.Scalar()) : "";
  if (text == "0" || text == "false") {
    return false;
  }
  if (text == "1" || text == "true") {
    return true;
  }
  Fail(path, "'negate' must be 0 or 1");
}

MapMode ParseMode(const YAML::Node& root, const fs::path& path) {
  const YAML::Node node = root["mode"];
  if (!node.IsDefined() || node.IsNull()) {
    return MapMode::kTrinary;
  }
  const std::string text = node.IsScalar() ? Lower(node.Scalar()) : "";
  if (text == "trinary") {
    return MapMode::kTrinary;
  }
  if (text == "scale") {
    return MapMode::kScale;
  }
  if (text == "raw") {
    return MapMode::kRaw;
  }
  Fail(path, "'mode' must be trinary, scale or raw, got '" +
                 (node.IsScalar() ? node.Scalar() : std::string("?")) + "'");
}

MapYaml Parse(const YAML::Node& root, const fs::path& path) {
  MapYaml meta;
  meta.image = ImagePath(root, path);
  meta.yaml = path;
  meta.resolution = Number(Require(root, "resolution", path), "resolution", path);
  if (meta.resolution <= 0.0) {
    Fail(path, "'resolution' must be positive (metres per cell)");
  }
  meta.origin = ParseOrigin(root, path);
  meta.negate = ParseNegate(root, path);
  meta.occupied_thresh = Threshold(root, "occupied_thresh", meta.occupied_thresh, path);
  meta.free_thresh = Threshold(root, "free_thresh", meta.free_thresh, path);
  if (meta.free_thresh > meta.occupied_thresh) {
    Fail(path, "'free_thresh' must not exceed 'occupied_thresh'");
  }
  meta.mode = ParseMode(root, path);
  return meta;
}

}  // namespace

MapYaml ReadMapYaml(const fs::path& yaml_path) {
  const YAML::Node root = LoadDocument(yaml_path);
  try {
    return Parse(root, yaml_path);
  } catch (const YAML::Exception& e) {
    // Defensive: the checks above should leave nothing for yaml-cpp to reject.
    Fail(yaml_path, "bad map metadata: " + e.msg);
  }
}

}  // namespace fcmi::io
