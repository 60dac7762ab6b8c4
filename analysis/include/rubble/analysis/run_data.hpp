// Run-file content the analysis needs beyond what rubble::RunReader exposes, and a fast
// positions-only frame reader.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

// Optional datasets and attributes (absent in files of runs that predate them).
struct RunExtras {
  std::vector<std::int8_t> failure_cause;     // /elements/failure_cause [E]; empty if absent
  std::optional<double> removal_time;         // root attribute `removal_time` [s]
  std::optional<std::string> end_phase;       // root attribute `end_phase`
  std::optional<std::string> service_status;  // root attribute `service_status`
};

// Reads the optional content of reader's file. Throws InputError (one line naming the file and
// the dataset) when /elements/failure_cause exists but has the wrong shape or cannot be read.
// Numeric `end_phase` / `service_status` attributes are returned as their decimal text.
RunExtras ReadRunExtras(const RunReader& reader);

// Reads /nodes/position of one frame at a time, nothing else: a frame of N nodes costs one
// chunk of 24 N bytes (decompressed), about a quarter of RunReader::ReadFrame.
class PositionReader {
 public:
  // Opens reader.path() a second time (read-only). Throws InputError when that fails.
  explicit PositionReader(const RunReader& reader);
  ~PositionReader();
  PositionReader(const PositionReader&) = delete;
  PositionReader& operator=(const PositionReader&) = delete;
  // Frame k (0 <= k < reader.NumFrames()) into `position` (resized to N).
  void Read(std::int64_t k, std::vector<Vec3>& position) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rubble::analysis
