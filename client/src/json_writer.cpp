#include "json_writer.hpp"

#include <array>
#include <cmath>
#include <cstdio>

namespace fcmi::cli {

namespace {

// The length of the well-formed UTF-8 sequence at the start of `text`, or 0 (overlong forms,
// surrogates and code points above U+10FFFF are not well-formed).
std::size_t Utf8SequenceLength(std::string_view text) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(text[i]); };
  const unsigned char lead = byte(0);
  std::size_t length = 0;
  unsigned char lo = 0x80;  // the range of the second byte
  unsigned char hi = 0xBF;
  if (lead >= 0xC2 && lead <= 0xDF) {
    length = 2;
  } else if (lead >= 0xE0 && lead <= 0xEF) {
    length = 3;
    if (lead == 0xE0) lo = 0xA0;
    if (lead == 0xED) hi = 0x9F;
  } else if (lead >= 0xF0 && lead <= 0xF4) {
    length = 4;
    if (lead == 0xF0) lo = 0x90;
    if (lead == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (text.size() < length || byte(1) < lo || byte(1) > hi) return 0;
  for (std::size_t i = 2; i < length; ++i) {
    if (byte(i) < 0x80 || byte(i) > 0xBF) return 0;
  }
  return length;
}

}  // namespace

std::string JsonQuote(std::string_view text) {
  std::string out = "\"";
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          std::array<char, 8> escaped{};
          std::snprintf(escaped.data(), escaped.size(), "\\u%04x", c);
          out += escaped.data();
        } else if (static_cast<unsigned char>(c) < 0x80) {
          out += c;
        } else if (const std::size_t length = Utf8SequenceLength(text.substr(i)); length > 0) {
          out.append(text.substr(i, length));
          i += length - 1;
        } else {
          // JSON text is UTF-8: a byte that is not (a file name in another encoding) becomes
          // the replacement character.
          out += "\\ufffd";
        }
    }
  }
  return out + "\"";
}

void JsonWriter::Key(std::string_view key) {
  if (!first_) {
    out_ += ',';
  }
  first_ = false;
  if (depth_ > 0) {
    out_ += '\n' + std::string(2 * static_cast<std::size_t>(depth_), ' ');
  }
  if (!key.empty()) {
    out_ += JsonQuote(key) + ": ";
  }
}

void JsonWriter::Open(char bracket, std::string_view key) {
  Key(key);
  out_ += bracket;
  ++depth_;
  first_ = true;
}

void JsonWriter::Close(char bracket) {
  --depth_;
  if (!first_) {
    out_ += '\n' + std::string(2 * static_cast<std::size_t>(depth_), ' ');
  }
  out_ += bracket;
  first_ = false;
}

void JsonWriter::BeginObject(std::string_view key) { Open('{', key); }
void JsonWriter::EndObject() { Close('}'); }
void JsonWriter::BeginArray(std::string_view key) { Open('[', key); }
void JsonWriter::EndArray() { Close(']'); }

void JsonWriter::String(std::string_view key, std::string_view value) {
  Key(key);
  out_ += JsonQuote(value);
}

void JsonWriter::Number(std::string_view key, double value) {
  Key(key);
  if (!std::isfinite(value)) {
    out_ += "null";
    return;
  }
  std::array<char, 32> buffer{};
  std::snprintf(buffer.data(), buffer.size(), "%.10g", value);
  out_ += buffer.data();
}

void JsonWriter::Integer(std::string_view key, long long value) {
  Key(key);
  out_ += std::to_string(value);
}

void JsonWriter::Unsigned(std::string_view key, unsigned long long value) {
  Key(key);
  out_ += std::to_string(value);
}

void JsonWriter::Null(std::string_view key) {
  Key(key);
  out_ += "null";
}

void JsonWriter::Bool(std::string_view key, bool value) {
  Key(key);
  out_ += value ? "true" : "false";
}

}  // namespace fcmi::cli
