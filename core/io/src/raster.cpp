#include "raster.hpp"

#include <algorithm>
#include <cmath>

#include "font5x7.hpp"

namespace fcmi::io::detail {

RgbImage BlankImage(int width, int height, Rgb colour) {
  RgbImage image;
  image.width = width;
  image.height = height;
  image.pixels.resize(3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  FillRect(image, 0, 0, width, height, colour);
  return image;
}

void SetPixel(RgbImage& image, int x, int y, Rgb colour) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) {
    return;
  }
  const std::size_t i = 3 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                             static_cast<std::size_t>(x));
  image.pixels[i] = colour.r;
  image.pixels[i + 1] = colour.g;
  image.pixels[i + 2] = colour.b;
}

void FillRect(RgbImage& image, int x, int y, int width, int height, Rgb colour) {
  const int x0 = std::max(x, 0);
  const int y0 = std::max(y, 0);
  const int x1 = std::min(x + width, image.width);
  const int y1 = std::min(y + height, image.height);
  for (int py = y0; py < y1; ++py) {
    for (int px = x0; px < x1; ++px) {
      SetPixel(image, px, py, colour);
    }
  }
}

void StrokeRect(RgbImage& image, int x, int y, int width, int height, Rgb colour) {
  FillRect(image, x, y, width, 1, colour);
  FillRect(image, x, y + height - 1, width, 1, colour);
  FillRect(image, x, y, 1, height, colour);
  FillRect(image, x + width - 1, y, 1, height, colour);
}

void DrawRing(RgbImage& image, double cx, double cy, double radius, double half_width, Rgb colour) {
  const double outer = radius + half_width;
  const int x0 = static_cast<int>(std::floor(cx - outer));
  const int y0 = static_cast<int>(std::floor(cy - outer));
  const int x1 = static_cast<int>(std::ceil(cx + outer));
  const int y1 = static_cast<int>(std::ceil(cy + outer));
  for (int py = y0; py <= y1; ++py) {
    for (int px = x0; px <= x1; ++px) {
      const double d = std::hypot(px + 0.5 - cx, py + 0.5 - cy);
      if (std::abs(d - radius) <= half_width) {
        SetPixel(image, px, py, colour);
      }
    }
  }
}

int TextWidth(std::string_view text, int scale) {
  if (text.empty()) {
    return 0;
  }
  return (static_cast<int>(text.size()) * kGlyphAdvance - 1) * scale;
}

int TextHeight(int scale) { return kGlyphHeight * scale; }

void DrawText(RgbImage& image, int x, int y, std::string_view text, int scale, Rgb colour) {
  for (std::size_t i = 0; i < text.size(); ++i) {
    const Glyph& glyph = GlyphFor(text[i]);
    const int left = x + static_cast<int>(i) * kGlyphAdvance * scale;
    for (int row = 0; row < kGlyphHeight; ++row) {
      for (int column = 0; column < kGlyphWidth; ++column) {
        if ((glyph[row] >> (kGlyphWidth - 1 - column) & 1U) != 0) {
          FillRect(image, left + column * scale, y + row * scale, scale, scale, colour);
        }
      }
    }
  }
}

void DrawOutlinedText(RgbImage& image, int x, int y, std::string_view text, int scale, Rgb colour,
                      Rgb outline) {
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      DrawText(image, x + dx * scale, y + dy * scale, text, scale, outline);
    }
  }
  DrawText(image, x, y, text, scale, colour);
}

}  // namespace fcmi::io::detail
