// SPDX-License-Identifier: MIT
#include "kiloservo/detect/labelling.hpp"

#include <gtest/gtest.h>

namespace kiloservo::detect {
namespace {

Image from_rows(const std::vector<std::string>& rows) {
  Image image(static_cast<int>(rows[0].size()), static_cast<int>(rows.size()));
  for (int y = 0; y < image.height(); ++y)
    for (int x = 0; x < image.width(); ++x)
      image.view()(x, y) =
          rows[static_cast<std::size_t>(y)][static_cast<std::size_t>(x)] == '#' ? 200 : 40;
  return image;
}

TEST(Labelling, FindsEachBlobsBoxAreaAndBorderContact) {
  const Image image = from_rows({
      "##........",
      "......###.",
      ".##...#.#.",
      ".##...###.",
      "..........",
  });
  LabellingWorkspace ws(10, 5, 16);
  ASSERT_EQ(label_blobs(image.view(), 100, Polarity::bright, ws), LabelStatus::ok);
  const auto blobs = ws.blobs();
  ASSERT_EQ(blobs.size(), 3u);
  EXPECT_TRUE(blobs[0].touches_border);
  EXPECT_EQ(blobs[1].box.x, 6);
  EXPECT_EQ(blobs[1].box.y, 1);
  EXPECT_EQ(blobs[1].box.width, 3);
  EXPECT_EQ(blobs[1].box.height, 3);
  EXPECT_EQ(blobs[1].area_px, 8);  // a ring: the hole is not part of it
  EXPECT_FALSE(blobs[1].touches_border);
  EXPECT_EQ(blobs[2].area_px, 4);
}

TEST(Labelling, JoinsDiagonalNeighboursAndUShapes) {
  const Image image = from_rows({
      "..........",
      ".#.....#..",
      "..#..#.#..",
      "...#.###..",
      "..........",
  });
  LabellingWorkspace ws(10, 5, 16);
  ASSERT_EQ(label_blobs(image.view(), 100, Polarity::bright, ws), LabelStatus::ok);
  ASSERT_EQ(ws.blobs().size(), 2u);
  EXPECT_EQ(ws.blobs()[0].area_px, 3);
  EXPECT_EQ(ws.blobs()[1].area_px, 6);  // both arms of the U meet in the last row
  EXPECT_EQ(ws.blobs()[1].box.x, 5);
}

TEST(Labelling, DarkPolarityLabelsTheDarkSide) {
  const Image image = from_rows({
      "##########",
      "##..######",
      "##..######",
      "##########",
  });
  LabellingWorkspace ws(10, 4, 16);
  ASSERT_EQ(label_blobs(image.view(), 100, Polarity::dark, ws), LabelStatus::ok);
  ASSERT_EQ(ws.blobs().size(), 1u);
  EXPECT_EQ(ws.blobs()[0].area_px, 4);
  EXPECT_FALSE(ws.blobs()[0].touches_border);
}

TEST(Labelling, KeepsTheFirstBlobsWhenTheWorkspaceIsFull) {
  const Image image = from_rows({"#.#.#.#.#."});
  LabellingWorkspace ws(10, 1, 3);
  EXPECT_EQ(label_blobs(image.view(), 100, Polarity::bright, ws), LabelStatus::too_many_blobs);
  EXPECT_EQ(ws.blobs().size(), 3u);
  EXPECT_EQ(ws.dropped_blobs(), 2u);
}

TEST(Labelling, RefusesAnImageLargerThanItsWorkspace) {
  const Image image(12, 4);
  LabellingWorkspace ws(10, 4, 16);
  EXPECT_EQ(label_blobs(image.view(), 100, Polarity::bright, ws), LabelStatus::image_too_large);
}

}  // namespace
}  // namespace kiloservo::detect
