// A minimal streaming JSON writer (internal to rubble::analysis): objects, arrays, strings,
// numbers, booleans and null, pretty-printed with two-space indentation. Non-finite numbers
// are written as null (JSON has no NaN or infinity).
#pragma once

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace rubble::analysis {

class JsonWriter {
 public:
  explicit JsonWriter(std::ostream& out) : out_(out) {}

  void BeginObject() { Open('{'); }
  void EndObject() { Close('}'); }
  void BeginArray() { Open('['); }
  void EndArray() { Close(']'); }
  // The key of the next value inside an object.
  JsonWriter& Key(std::string_view key);

  void String(std::string_view s);
  void Number(double x);
  void Integer(std::int64_t x);
  void Bool(bool b);
  void Null();
  void OptionalBool(const std::optional<bool>& b) { b ? Bool(*b) : Null(); }
  void OptionalString(const std::optional<std::string>& s) { s ? String(*s) : Null(); }
  void OptionalNumber(const std::optional<double>& x) { x ? Number(*x) : Null(); }
  // Arrays of numbers on one line.
  void Numbers(const std::vector<double>& xs);
  void Integers(const std::vector<int>& xs);

 private:
  void Open(char bracket);
  void Close(char bracket);
  void BeforeValue();
  void Newline();

  std::ostream& out_;
  struct Level {
    bool first = true;
    bool inline_array = false;
  };
  std::vector<Level> levels_;
  bool after_key_ = false;
};

// `s` as a JSON string literal, quotes included.
std::string JsonQuote(std::string_view s);

}  // namespace rubble::analysis
