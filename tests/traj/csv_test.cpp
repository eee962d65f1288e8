// SPDX-License-Identifier: MIT
// io::CsvTable (kept with its only user until tests/io takes it).
#include "kiloservo/io/csv.hpp"

#include <gtest/gtest.h>

namespace kiloservo::io {
namespace {

TEST(CsvTable, ReadsHeaderRowsAndAbsentCells) {
  auto table =
      parse_csv("# comment\n t , position,velocity\r\n0,1.5,\n\n1,-2e3\n2,+3,4\n", "f.csv");
  ASSERT_TRUE(table) << table.error().what();
  ASSERT_EQ(table->columns.size(), 3U);
  EXPECT_EQ(table->columns[0], "t");
  EXPECT_EQ(*table->column("velocity"), 2U);
  ASSERT_EQ(table->rows.size(), 3U);
  EXPECT_EQ(table->rows[0].line, 3U);
  EXPECT_EQ(*table->rows[0].cells[1], 1.5);
  EXPECT_FALSE(table->rows[0].cells[2]);
  EXPECT_FALSE(table->rows[1].cells[2]);
  EXPECT_EQ(*table->rows[1].cells[1], -2000.0);
  EXPECT_EQ(*table->rows[2].cells[1], 3.0);
  EXPECT_EQ(table->rows[2].line, 6U);
}

TEST(CsvTable, ReportsEveryBadCell) {
  auto table = parse_csv("a,b,a\n1,x\n1e999,2,3,4\n", "f.csv");
  ASSERT_FALSE(table);
  const auto& m = table.error().messages();
  ASSERT_EQ(m.size(), 4U);
  EXPECT_EQ(m[0], "f.csv:1: header column 3 'a' repeats an earlier column");
  EXPECT_EQ(m[1], "f.csv:2: column 2 (b): 'x' is not a number");
  EXPECT_EQ(m[2], "f.csv:3: column 1 (a): '1e999' is out of the range of a double");
  EXPECT_EQ(m[3], "f.csv:3: 4 cells, but the header names only 3 columns");
}

TEST(CsvTable, ReportsMissingHeaderAndCapsMessages) {
  auto empty = parse_csv("\n# only a comment\n", "e.csv");
  ASSERT_FALSE(empty);
  EXPECT_EQ(empty.error().what(), "e.csv: no header line (the column names, e.g. t,position)");
  std::string many = "a\n";
  for (int i = 0; i < 80; ++i) many += "x\n";
  auto capped = parse_csv(many, "m.csv");
  ASSERT_FALSE(capped);
  EXPECT_EQ(capped.error().messages().size(), kCsvMaxMessages + 1);
  EXPECT_EQ(capped.error().messages().back(), "m.csv: and 30 more errors");
}

}  // namespace
}  // namespace kiloservo::io
