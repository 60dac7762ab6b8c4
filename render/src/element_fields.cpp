// The plastic law's per-element datasets added to a run file, through the engine (see
// element_fields.hpp).
#include "rubble/render/element_fields.hpp"

#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"  // InputError

namespace rubble::render {

void WriteElementField(const std::string& run_path, const std::string& name,
                       const std::vector<float>& values, std::int64_t frames,
                       std::int64_t elements) {
  if (name != "damage" && name != "plastic") {
    throw InputError("WriteElementField: unknown field '" + name + "' (damage | plastic)");
  }
  if (frames < 0 || elements < 0 || values.size() != static_cast<std::size_t>(frames * elements)) {
    throw InputError("WriteElementField: values size != frames x elements");
  }
  AddElementSeries(run_path, name, std::vector<double>(values.begin(), values.end()));
}

void WriteFailureCause(const std::string& run_path, const std::vector<std::int8_t>& cause) {
  AddFailureCause(run_path, cause);
}

}  // namespace rubble::render
