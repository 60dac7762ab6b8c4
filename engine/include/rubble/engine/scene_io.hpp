// Reading scene files (TOML). Reference: docs/scene-format.md.
#pragma once

#include <string>
#include <string_view>

#include "rubble/engine/scene.hpp"

namespace rubble {

// Reads and validates a scene file. A [frame] table is expanded by GenerateFrame (frame.hpp).
// Throws InputError with one line "FILE: key 'KEY': value 'VALUE': what is wrong".
Scene LoadScene(const std::string& path);
// Same, from text; `path` is only used in messages and stored in Scene::source_path.
Scene ParseScene(std::string_view toml_text, const std::string& path);

}  // namespace rubble
