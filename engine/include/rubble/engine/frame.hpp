// The paper's regular frame generator (Sec. "Construction of the framed structures" and
// "Model Description"): columns, principal beams and slab grids of Euler-Bernoulli elements.
#pragma once

#include "rubble/engine/scene.hpp"

namespace rubble {

// Fills scene.materials, sections, nodes (with classification, masses by Eq. (1) plus G_d,
// radii 90 % of the shortest connected element, base nodes clamped), elements and the live
// load Q as nodal loads; sets scene.frame = params. Throws InputError on invalid params.
void GenerateFrame(const FrameParams& params, Scene& scene);

}  // namespace rubble
