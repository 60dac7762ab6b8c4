// Files for the tests of every module: a scoped temporary directory and whole-file reads.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace rubble::test {

// A fresh temporary directory, removed with its files when the test ends.
struct ScopedDir {
  std::filesystem::path path;
  ScopedDir() {
    static int counter = 0;
    path = std::filesystem::temp_directory_path() /
           ("rubble_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScopedDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  // The path of a file in the directory, as a string.
  std::string File(const std::string& name) const { return (path / name).string(); }
  ScopedDir(const ScopedDir&) = delete;
  ScopedDir& operator=(const ScopedDir&) = delete;
};

inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace rubble::test
