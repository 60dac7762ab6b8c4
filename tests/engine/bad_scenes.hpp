// Bad scene texts and the one-line refusal each must get (docs/scene-format.md, "Validation
// and error messages"): the scene-reading tests' shared check.
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rubble/engine/scene_io.hpp"

namespace rubble::test {

struct BadCase {
  const char* name;
  std::string text;   // the scene
  std::string key;    // the key the message names
  std::string value;  // the value it quotes
  std::string what;   // a piece of the explanation
};

// Every case is refused with an InputError of one line that starts with
// "bad.toml: key 'KEY': value 'VALUE" and contains WHAT.
inline void ExpectRefusedInOneLine(const std::vector<BadCase>& cases) {
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    try {
      ParseScene(c.text, "bad.toml");
      ADD_FAILURE() << "no InputError for: " << c.name;
    } catch (const InputError& e) {
      const std::string message = e.what();
      const std::string head = "bad.toml: key '" + c.key + "': value '" + c.value;
      EXPECT_EQ(message.rfind(head, 0), 0u) << message;
      EXPECT_NE(message.find(c.what), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
  }
}

}  // namespace rubble::test
