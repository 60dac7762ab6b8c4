// libFuzzer target: scene text -> Scene -> Simulation, the path of `rubble run SCENE` up to the
// first step, in memory (ParseScene reads no file). docs/RELIABILITY.md, "Sanitizers and
// fuzzing". The contract checked: any text either gives a scene (and a model, a stability
// estimate and a dt) or throws InputError; anything else (another exception, a crash, a
// sanitizer report, a hang, an allocation beyond -malloc_limit_mb) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "rubble/engine/scene.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace {

// Models larger than this are parsed and validated but not built: a valid 40 x 40 x 10 frame is
// not a bug, only slow (kMaxFrameNodes, the reader's limit, is far larger).
constexpr std::size_t kMaxModelNodes = 5000;
constexpr std::size_t kMaxModelElements = 20000;
// A few steps, so that the contact grid and the element laws see the parsed state.
constexpr std::int64_t kSteps = 3;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    rubble::Scene scene = rubble::ParseScene(text, "fuzz.toml");
    if (scene.nodes.size() > kMaxModelNodes || scene.elements.size() > kMaxModelElements) {
      return 0;
    }
    rubble::Simulation sim(scene, 1);
    sim.Advance(kSteps);
    std::string why;
    (void)sim.StateIsSane(1000.0, &why);
  } catch (const rubble::InputError&) {
    // The documented rejection: one line naming the file, the key and the value.
  }
  return 0;
}
