#pragma once

#include <string>
#include <string_view>

namespace fcmi::cli {

// A minimal streaming JSON writer for the result summary: objects, arrays, strings and
// numbers (non-finite numbers become null). The caller keeps the nesting balanced.
class JsonWriter {
 public:
  void BeginObject(std::string_view key = {});
  void EndObject();
  void BeginArray(std::string_view key);
  void EndArray();
  void String(std::string_view key, std::string_view value);
  void Number(std::string_view key, double value);
  void Integer(std::string_view key, long long value);
  void Unsigned(std::string_view key, unsigned long long value);
  void Null(std::string_view key);
  void Bool(std::string_view key, bool value);

  [[nodiscard]] const std::string& str() const { return out_; }

 private:
  void Key(std::string_view key);
  void Open(char bracket, std::string_view key);
  void Close(char bracket);

  std::string out_;
  int depth_ = 0;
  bool first_ = true;
};

[[nodiscard]] std::string JsonQuote(std::string_view text);

}  // namespace fcmi::cli
