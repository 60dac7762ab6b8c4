// The one writer of CSV cells and lines for every table rubble writes (the sweep's table,
// ensemble and boundaries, the accuracy study, the fragment list): one number format and one
// quoting rule, so that pandas, numpy and a spreadsheet read every table alike.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace rubble::csv {

// A real number with 9 significant digits (%.9g: a bracket's midpoint prints as 0.8246095,
// not 0.82460950000000008); NaN as an empty cell (a missing value to pandas and numpy),
// infinities as "inf" / "-inf".
std::string Number(double v);
// An integer as it is.
std::string Integer(std::int64_t v);
// A text cell: as it is, or quoted (RFC 4180: quotes doubled) when it holds a comma, a quote
// or a line break; a line break becomes a space, so that a row is one line.
std::string Text(std::string_view s);
// One line: the cells joined by commas, then a newline.
std::string Line(const std::vector<std::string>& cells);

}  // namespace rubble::csv
