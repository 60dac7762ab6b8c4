// Checks of the files and directories a subcommand will write, made before it starts (before the
// banner, before a long run or analysis), each failure an InputError of one line naming the
// option and the path (docs/RELIABILITY.md).
#pragma once

#include <string>

namespace rubble::app {

// An output file: its directory exists and is writable, it is not a directory, not the same file as
// `input` (when given), and when it exists it is only overwritten with `force` (else "exists
// (pass --force to overwrite it)").
void CheckOutputFile(const std::string& path, const std::string& option, bool force,
                     const std::string& input = "", const std::string& input_name = "input");
// An output directory: it, or its nearest existing ancestor, is a writable directory (the
// command creates what is missing when it writes; nothing is created here).
void CheckOutputDirectory(const std::string& path, const std::string& option);
// Both name the same existing file (same device and inode).
bool SameFile(const std::string& a, const std::string& b);

}  // namespace rubble::app
