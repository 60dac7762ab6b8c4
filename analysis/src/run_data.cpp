// Optional run-file content, through RunReader (see run_data.hpp).
#include "rubble/analysis/run_data.hpp"

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

std::optional<std::string> AttributeText(const RunReader& reader, const std::string& name) {
  if (auto s = reader.StringAttribute(name)) return s;
  if (auto x = reader.NumberAttribute(name)) return FormatNumber(*x);
  return std::nullopt;
}

}  // namespace

RunExtras ReadRunExtras(const RunReader& reader) {
  RunExtras extras;
  extras.removal_time = reader.NumberAttribute("removal_time");
  extras.end_phase = AttributeText(reader, "end_phase");
  extras.service_status = AttributeText(reader, "service_status");
  extras.failure_cause = reader.ReadFailureCause();
  return extras;
}

}  // namespace rubble::analysis
