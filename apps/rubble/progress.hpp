// Progress display for long runs: a bar on a terminal, plain periodic lines otherwise.
#pragma once

#include "rubble/engine/simulation.hpp"

namespace rubble::app {

class ProgressPrinter {
 public:
  explicit ProgressPrinter(bool quiet);
  void operator()(const RunProgress& p);
  void Finish();

 private:
  bool tty_ = false, quiet_ = false, open_line_ = false, done_line_ = false;
  double last_line_wall_ = -1e30;
};

}  // namespace rubble::app
