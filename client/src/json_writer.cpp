#include "json_writer.hpp"

#include <array>
#include <cmath>
#include <cstdio>

namespace fcmi::cli {

std::string JsonQuote(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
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
        } else {
          out += c;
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

void JsonWriter::Null(std::string_view key) {
  Key(key);
  out_ += "null";
}

void JsonWriter::Bool(std::string_view key, bool value) {
  Key(key);
  out_ += value ? "true" : "false";
}

}  // namespace fcmi::cli
