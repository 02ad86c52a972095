#include "fcmi/distance_transform.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace fcmi {

namespace {

constexpr double kFar = std::numeric_limits<double>::infinity();

// 1D squared distance transform of f over n samples (Felzenszwalb and Huttenlocher): d[q] =
// min over p of (q - p)^2 + f[p], from the lower envelope of the parabolas rooted at finite
// samples. f[0] must be finite (the border ring sees to it). `v` and `z` are scratch of size
// n and n + 1.
void Transform1D(const double* f, int n, double* d, std::vector<int>& v, std::vector<double>& z) {
  int k = 0;
  v[0] = 0;
  z[0] = -kFar;
  z[1] = kFar;
  for (int q = 1; q < n; ++q) {
    if (f[q] == kFar) continue;
    double s = 0.0;
    // Drop the parabolas q's hides; z[0] = -inf stops this at the first.
    while (true) {
      const int p = v[k];
      s = ((f[q] + static_cast<double>(q) * q) - (f[p] + static_cast<double>(p) * p)) /
          (2.0 * (q - p));
      if (s > z[k]) break;
      --k;
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kFar;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const int p = v[k];
    d[q] = static_cast<double>(q - p) * (q - p) + f[p];
  }
}

}  // namespace

std::vector<float> DistanceToObstacles(const GridGeometry& geometry,
                                       std::span<const std::uint8_t> obstacle) {
  if (obstacle.size() != geometry.CellCount()) {
    throw std::invalid_argument("obstacle mask has " + std::to_string(obstacle.size()) +
                                " cells, expected " + std::to_string(geometry.CellCount()));
  }
  // A ring of obstacle cells around the grid stands for the space outside it.
  const int w = geometry.width + 2;
  const int h = geometry.height + 2;
  std::vector<double> squared(static_cast<std::size_t>(w) * h, kFar);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool border = x == 0 || y == 0 || x == w - 1 || y == h - 1;
      if (border || obstacle[geometry.Index(x - 1, y - 1)] != 0) {
        squared[static_cast<std::size_t>(y) * w + x] = 0.0;
      }
    }
  }
  const int longest = std::max(w, h);
  std::vector<int> v(static_cast<std::size_t>(longest));
  std::vector<double> z(static_cast<std::size_t>(longest) + 1);
  std::vector<double> line(static_cast<std::size_t>(longest));
  std::vector<double> out(static_cast<std::size_t>(longest));
  for (int x = 0; x < w; ++x) {
    for (int y = 0; y < h; ++y) line[y] = squared[static_cast<std::size_t>(y) * w + x];
    Transform1D(line.data(), h, out.data(), v, z);
    for (int y = 0; y < h; ++y) squared[static_cast<std::size_t>(y) * w + x] = out[y];
  }
  for (int y = 0; y < h; ++y) {
    double* row = squared.data() + static_cast<std::size_t>(y) * w;
    Transform1D(row, w, out.data(), v, z);
    std::copy(out.begin(), out.begin() + w, row);
  }
  std::vector<float> distance(geometry.CellCount());
  for (int y = 0; y < geometry.height; ++y) {
    for (int x = 0; x < geometry.width; ++x) {
      distance[geometry.Index(x, y)] =
          static_cast<float>(std::sqrt(squared[static_cast<std::size_t>(y + 1) * w + (x + 1)]));
    }
  }
  return distance;
}

}  // namespace fcmi
