#include "outputs.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "rubble/engine/scene.hpp"

namespace rubble::app {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void Fail(const std::string& option, const std::string& path, const std::string& why) {
  throw InputError(option + ": value '" + path + "': " + why);
}

}  // namespace

bool SameFile(const std::string& a, const std::string& b) {
  struct stat sa {
  }, sb{};
  if (::stat(a.c_str(), &sa) != 0 || ::stat(b.c_str(), &sb) != 0) return false;
  return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

void CheckOutputFile(const std::string& path, const std::string& option, bool force,
                     const std::string& input, const std::string& input_name) {
  if (path.empty()) Fail(option, path, "empty path");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) Fail(option, path, "is a directory");
    if (!input.empty() && SameFile(path, input))
      Fail(option, path, "is the " + input_name + " file " + input);
    if (!force) Fail(option, path, "exists (pass --force to overwrite it)");
    if (::access(path.c_str(), W_OK) != 0) Fail(option, path, std::strerror(errno));
    return;
  }
  if (errno != ENOENT) Fail(option, path, std::strerror(errno));
  fs::path parent = fs::path(path).parent_path();
  if (parent.empty()) parent = ".";
  struct stat dir {};
  if (::stat(parent.c_str(), &dir) != 0) {
    Fail(option, path, "cannot create: directory " + parent.string() + ": " + std::strerror(errno));
  }
  if (!S_ISDIR(dir.st_mode))
    Fail(option, path, "cannot create: " + parent.string() + " is not a directory");
  if (::access(parent.c_str(), W_OK | X_OK) != 0) {
    Fail(option, path, "cannot create: directory " + parent.string() + ": " + std::strerror(errno));
  }
}

void CheckOutputDirectory(const std::string& path, const std::string& option) {
  if (path.empty()) Fail(option, path, "empty path");
  // The directory, or the nearest ancestor that exists (the command creates the rest later):
  // a directory this process may write in. Nothing is created here.
  fs::path p = fs::path(path);
  struct stat st {};
  while (::stat(p.c_str(), &st) != 0) {
    if (errno != ENOENT) Fail(option, path, p.string() + ": " + std::strerror(errno));
    fs::path parent = p.parent_path();
    if (parent.empty()) parent = ".";
    if (parent == p) break;
    p = parent;
  }
  if (!S_ISDIR(st.st_mode)) Fail(option, path, p.string() + " is not a directory");
  if (::access(p.c_str(), W_OK | X_OK) != 0) {
    Fail(option, path, "cannot create or write in " + p.string() + ": " + std::strerror(errno));
  }
}

}  // namespace rubble::app
