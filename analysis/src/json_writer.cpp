// Minimal JSON writer (see json_writer.hpp).
#include "json_writer.hpp"

#include <cmath>
#include <cstdio>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

std::string JsonQuote(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  out += '"';
  return out;
}

void JsonWriter::Newline() {
  out_ << '\n';
  for (std::size_t i = 0; i < levels_.size(); ++i) out_ << "  ";
}

void JsonWriter::BeforeValue() {
  if (after_key_) {
    after_key_ = false;
    return;
  }
  if (levels_.empty()) return;
  Level& level = levels_.back();
  if (!level.first) out_ << ',';
  if (level.inline_array) {
    if (!level.first) out_ << ' ';
  } else {
    Newline();
  }
  level.first = false;
}

JsonWriter& JsonWriter::Key(std::string_view key) {
  BeforeValue();
  out_ << JsonQuote(key) << ": ";
  after_key_ = true;
  return *this;
}

void JsonWriter::Open(char bracket) {
  BeforeValue();
  out_ << bracket;
  levels_.push_back({});
}

void JsonWriter::Close(char bracket) {
  const Level level = levels_.back();
  levels_.pop_back();
  if (!level.first && !level.inline_array) Newline();
  out_ << bracket;
  if (levels_.empty()) out_ << '\n';
}

void JsonWriter::String(std::string_view s) {
  BeforeValue();
  out_ << JsonQuote(s);
}

void JsonWriter::Number(double x) {
  BeforeValue();
  if (std::isfinite(x)) {
    out_ << FormatNumber(x);
  } else {
    out_ << "null";
  }
}

void JsonWriter::Integer(std::int64_t x) {
  BeforeValue();
  out_ << x;
}

void JsonWriter::Bool(bool b) {
  BeforeValue();
  out_ << (b ? "true" : "false");
}

void JsonWriter::Null() {
  BeforeValue();
  out_ << "null";
}

void JsonWriter::Numbers(const std::vector<double>& xs) {
  Open('[');
  levels_.back().inline_array = true;
  for (double x : xs) Number(x);
  Close(']');
}

void JsonWriter::Integers(const std::vector<int>& xs) {
  Open('[');
  levels_.back().inline_array = true;
  for (int x : xs) Integer(x);
  Close(']');
}

}  // namespace rubble::analysis
