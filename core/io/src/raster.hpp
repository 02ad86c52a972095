#pragma once

#include <string_view>

#include "fcmi/io/heatmap.hpp"

namespace fcmi::io::detail {

// Drawing primitives on an RgbImage; everything is clipped to the image.
[[nodiscard]] RgbImage BlankImage(int width, int height, Rgb colour);
void SetPixel(RgbImage& image, int x, int y, Rgb colour);
void FillRect(RgbImage& image, int x, int y, int width, int height, Rgb colour);
void StrokeRect(RgbImage& image, int x, int y, int width, int height, Rgb colour);
// Every pixel whose centre lies within half_width of the circle of `radius` about (cx, cy).
void DrawRing(RgbImage& image, double cx, double cy, double radius, double half_width, Rgb colour);

// Text in the 5x7 font, each dot `scale` pixels square, top-left corner at (x, y).
[[nodiscard]] int TextWidth(std::string_view text, int scale);
[[nodiscard]] int TextHeight(int scale);
void DrawText(RgbImage& image, int x, int y, std::string_view text, int scale, Rgb colour);
// The same with a one-dot outline, legible on any background.
void DrawOutlinedText(RgbImage& image, int x, int y, std::string_view text, int scale, Rgb colour,
                      Rgb outline);

}  // namespace fcmi::io::detail
