// The figures of a sweep (docs/sweeps.md), PNG, headless, from DIR/table.json and
// DIR/boundaries.json: the phase diagram, DR against alpha per beta and p(m / M_tot) per beta.
#pragma once

#include <string>

#include "rubble/studies/sweep.hpp"

namespace rubble::studies {

// Writes DIR/phase_diagram.png, DIR/dr_alpha.png, DIR/mass_distribution.png and (with an
// alpha_c_D boundary at two betas or more of a [frame] scene) DIR/psi_transition.png where the
// table has what they need (an alpha and a beta axis, runs with a DR, runs with fragments). A
// grid over one non-numeric key draws DIR/dr_by_KEY.png instead of the (beta, alpha) figures.
// Each figure is written by `write` (render::WritePlotPng in the CLI).
void WritePlots(const SweepSpec& spec, const std::string& dir, const PlotWriter& write);

}  // namespace rubble::studies
