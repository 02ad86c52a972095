#pragma once

#include <array>
#include <cstdint>

namespace fcmi::io::detail {

inline constexpr int kGlyphWidth = 5;
inline constexpr int kGlyphHeight = 7;
inline constexpr int kGlyphAdvance = 6;  // one blank column between glyphs

// Seven rows, top first; bit 4 of each row is the leftmost dot. Lower-case letters use the
// capitals; characters without a glyph draw as '?'.
using Glyph = std::array<std::uint8_t, kGlyphHeight>;
[[nodiscard]] const Glyph& GlyphFor(char c);

}  // namespace fcmi::io::detail
