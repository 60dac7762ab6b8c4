// libFuzzer target: bytes -> a temporary file -> RunReader (open, validate, read every
// attribute, the energies and up to kMaxFrames frames), what `rubble info`, `analyze` and
// `render` do first with a run file. docs/RELIABILITY.md, "Sanitizers and fuzzing". The
// contract checked: any file either reads or throws InputError; anything else is a finding.
// HDF5 itself is not instrumented (Debian's library), so a fault inside HDF5 shows as a crash
// without a report of the bad access; our code around it is instrumented.
#include <fcntl.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"

namespace {

constexpr std::int64_t kMaxFrames = 4;

// One temporary file per process, rewritten for every input and removed at exit.
std::string g_path;

void RemoveTemporary() {
  if (!g_path.empty()) unlink(g_path.c_str());
}

const std::string& TemporaryPath() {
  if (g_path.empty()) {
    const char* dir = std::getenv("TMPDIR");
    std::string pattern = std::string(dir && *dir ? dir : "/tmp") + "/rubble-fuzz-XXXXXX.h5";
    const int fd = mkstemps(pattern.data(), 3);
    if (fd < 0) {
      std::perror("run_file_fuzz: mkstemps");
      std::abort();
    }
    close(fd);
    g_path = pattern;
    std::atexit(RemoveTemporary);
  }
  return g_path;
}

void WriteAll(const std::string& path, const std::uint8_t* data, std::size_t size) {
  const int fd = open(path.c_str(), O_WRONLY | O_TRUNC);
  if (fd < 0) {
    std::perror("run_file_fuzz: open");
    std::abort();
  }
  while (size > 0) {
    const ssize_t n = write(fd, data, size);
    if (n <= 0) {
      std::perror("run_file_fuzz: write");
      std::abort();
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  close(fd);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = TemporaryPath();
  WriteAll(path, data, size);
  try {
    rubble::RunReader reader(path);
    (void)reader.Static();
    (void)reader.StatusText();
    (void)reader.Times();
    for (const rubble::RunAttribute& a : reader.Attributes()) {
      if (a.is_string)
        (void)reader.StringAttribute(a.name);
      else
        (void)reader.NumberAttribute(a.name);
    }
    (void)reader.ReadEnergies();
    rubble::Frame frame;
    const std::int64_t frames = reader.NumFrames();
    for (std::int64_t k = 0; k < frames && k < kMaxFrames; ++k) reader.ReadFrame(k, frame);
    if (frames > kMaxFrames) reader.ReadFrame(frames - 1, frame);
  } catch (const rubble::InputError&) {
    // The documented rejection: one line naming the file and the dataset.
  }
  return 0;
}
