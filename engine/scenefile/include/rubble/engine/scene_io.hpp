// Reading scene files (TOML). Reference: docs/scene-format.md.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "rubble/engine/scene.hpp"

namespace rubble {

// Reads and validates a scene file. A [frame] table is expanded by GenerateFrame (frame.hpp).
// Throws InputError with one line "FILE: key 'KEY': value 'VALUE': what is wrong".
Scene LoadScene(const std::string& path);
// Same, from text; `path` is only used in messages and stored in Scene::source_path.
Scene ParseScene(std::string_view toml_text, const std::string& path);

// The scene text with overrides applied, each "dotted.key=VALUE" with VALUE a TOML value
// (`simulation.t_end=2`, `frame.cells=[4,4,2]`, `protocol.equilibrium="dynamic"`); missing
// tables on the path are created. The result is TOML text (comments dropped) that
// ParseScene validates as usual, so a misspelt key fails there, naming the key. `origin` names
// the source of the overrides in messages (e.g. "--set"). Throws InputError for an override
// that is not KEY=VALUE, a VALUE that is not TOML, or a path through a non-table.
std::string ApplySceneOverrides(std::string_view toml_text, const std::string& path,
                                const std::vector<std::string>& overrides, std::string_view origin);
// Throws InputError "FILE:LINE:COL: TOML syntax error: ..." for the text that toml++ 3.3.0
// (Debian 12's) reads with undefined behaviour (an unreachable branch of its whitespace table,
// marzer/tomlplusplus #190, found by the scene fuzzer: docs/RELIABILITY.md 7): a non-ASCII
// character outside strings and comments (never valid TOML: bare keys are ASCII), or first
// after a line-ending backslash in a multi-line basic string. Every TOML text rubble reads goes
// through it before toml++ (scenes, --set values, sweep and study files).
void CheckTomlText(std::string_view toml_text, const std::string& path);
// Whether two scene texts say the same: equal texts, or texts that parse (CheckTomlText, then
// toml++) to equal tables, whatever their comments, layout or key order (a value of another
// type, 1 against 1.0, differs). `rubble run --resume` compares a run file's scene with the
// scene file so.
bool SameSceneContent(std::string_view a, std::string_view b);
// LoadScene with ApplySceneOverrides (no overrides: the file's text, as LoadScene).
Scene LoadScene(const std::string& path, const std::vector<std::string>& overrides,
                std::string_view origin = "--set");

}  // namespace rubble
