// The one CSV writer (rubble/engine/csv.hpp): its number format, quoting and lines.
#include "rubble/engine/csv.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace rubble {
namespace {

TEST(Csv, NumbersHaveNineDigitsAndMissingValuesAreEmpty) {
  EXPECT_EQ(csv::Number(0.5 * (0.81875 + 0.830469)), "0.8246095");
  EXPECT_EQ(csv::Number(1.0 / 3), "0.333333333");
  EXPECT_EQ(csv::Number(-2.5e-12), "-2.5e-12");
  EXPECT_EQ(csv::Number(std::nan("")), "");
  EXPECT_EQ(csv::Number(std::numeric_limits<double>::infinity()), "inf");
  EXPECT_EQ(csv::Number(-std::numeric_limits<double>::infinity()), "-inf");
  EXPECT_EQ(csv::Integer(-40123), "-40123");
}

TEST(Csv, TextIsQuotedOnlyWhereItMustBe) {
  EXPECT_EQ(csv::Text("alpha_c_D"), "alpha_c_D");
  EXPECT_EQ(csv::Text("a,b"), "\"a,b\"");
  EXPECT_EQ(csv::Text("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(csv::Text("two\nlines"), "\"two lines\"");
  EXPECT_EQ(csv::Line({"a", csv::Number(1.5), ""}), "a,1.5,\n");
  EXPECT_EQ(csv::Line({}), "\n");
}

}  // namespace
}  // namespace rubble
