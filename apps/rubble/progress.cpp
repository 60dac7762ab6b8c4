#include "progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace rubble::app {

ProgressPrinter::ProgressPrinter(bool quiet) : tty_(isatty(fileno(stderr)) != 0), quiet_(quiet) {}

void ProgressPrinter::operator()(const RunProgress& p) {
  if (quiet_) return;
  const double frac = p.t_end > 0 ? std::clamp(p.time / p.t_end, 0.0, 1.0) : 1.0;
  const double eta = frac > 0 && frac < 1 ? p.wall_s * (1 - frac) / frac : 0.0;
  if (tty_) {
    constexpr int kWidth = 30;
    char bar[kWidth + 1];
    const int filled = static_cast<int>(frac * kWidth);
    for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
    bar[kWidth] = '\0';
    std::fprintf(stderr, "\r[%s] t = %.4g / %.4g s  %.0f steps/s  ETA %.0f s   ", bar, p.time,
                 p.t_end, p.steps_per_s, eta);
    std::fflush(stderr);
    open_line_ = true;
  } else if (!done_line_ && (p.wall_s - last_line_wall_ >= 10.0 || frac >= 1.0)) {
    last_line_wall_ = p.wall_s;
    done_line_ = frac >= 1.0;  // the last frame and the end both report t_end: one line
    // Rounded down: a line before the end never reads 100 % (the end's line would repeat it).
    const double percent = done_line_ ? 100.0 : std::min(99.0, std::floor(100 * frac));
    std::fprintf(stderr,
                 "progress: t = %.4g / %.4g s (%.0f%%), %lld steps, %.0f steps/s, ETA %.0f s\n",
                 p.time, p.t_end, percent, static_cast<long long>(p.steps), p.steps_per_s, eta);
  }
}

void ProgressPrinter::Finish() {
  if (open_line_) std::fprintf(stderr, "\n");
  open_line_ = false;
}

}  // namespace rubble::app
