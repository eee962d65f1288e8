// SPDX-License-Identifier: MIT
#include "kiloservo/detect/labelling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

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
  EXPECT_EQ(blobs[0].border_px, 2);
  EXPECT_EQ(blobs[1].box.x, 6);
  EXPECT_EQ(blobs[1].box.y, 1);
  EXPECT_EQ(blobs[1].box.width, 3);
  EXPECT_EQ(blobs[1].box.height, 3);
  EXPECT_EQ(blobs[1].area_px, 8);  // a ring: the hole is not part of it
  EXPECT_EQ(blobs[1].border_px, 0);
  EXPECT_EQ(blobs[2].area_px, 4);
}

// A blob's longest line of adjacent pixels along a border, in a row or in a column: single
// pixels on two borders give 1 (noise joined to a feature just inside), two side by side 2.
TEST(Labelling, MeasuresEachBlobsLongestLineAlongTheBorder) {
  const Image image = from_rows({
      "..#.......",
      ".###...##.",
      ".###...###",
      "...#...###",
      "...#...#..",
  });
  LabellingWorkspace ws(10, 5, 16);
  ASSERT_EQ(label_blobs(image.view(), 100, Polarity::bright, ws), LabelStatus::ok);
  const auto blobs = ws.blobs();
  ASSERT_EQ(blobs.size(), 2u);
  EXPECT_EQ(blobs[0].border_px, 1);  // (2, 0) and (3, 4): single pixels on two borders
  EXPECT_EQ(blobs[1].border_px, 2);  // (9, 2) and (9, 3)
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
  EXPECT_EQ(ws.blobs()[0].border_px, 0);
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

// The blobs by flood fill (8-connectivity), in the order of their first pixel.
std::vector<Blob> flood_fill_blobs(ConstGrayView image, int threshold, bool bright) {
  const int w = image.width(), h = image.height();
  const auto fg = [&](int x, int y) { return bright == (image(x, y) > threshold); };
  const auto at = [w](int x, int y) {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
  };
  std::vector<int> seen(at(0, h), 0);  // blob id + 1
  std::vector<Blob> blobs;
  std::vector<std::pair<int, int>> stack;
  for (int y0 = 0; y0 < h; ++y0) {
    for (int x0 = 0; x0 < w; ++x0) {
      if (!fg(x0, y0) || seen[at(x0, y0)]) continue;
      int x_lo = x0, x_hi = x0, y_hi = y0, area = 0;
      const int id = static_cast<int>(blobs.size()) + 1;
      stack.assign(1, {x0, y0});
      seen[at(x0, y0)] = id;
      while (!stack.empty()) {
        const auto [x, y] = stack.back();
        stack.pop_back();
        ++area;
        x_lo = std::min(x_lo, x);
        x_hi = std::max(x_hi, x);
        y_hi = std::max(y_hi, y);
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = x + dx, ny = y + dy;
            if (nx < 0 || ny < 0 || nx >= w || ny >= h || !fg(nx, ny)) continue;
            int& s = seen[at(nx, ny)];
            if (s == 0) {
              s = id;
              stack.push_back({nx, ny});
            }
          }
        }
      }
      Blob b;
      b.box = {x_lo, y0, x_hi - x_lo + 1, y_hi - y0 + 1};
      b.area_px = area;
      // The longest line of its pixels along each border, pixel by pixel.
      const auto line = [&](int x, int y, int dx, int dy, int n) {
        int longest = 0, now = 0;
        for (int k = 0; k < n; ++k, x += dx, y += dy) {
          now = seen[at(x, y)] == id ? now + 1 : 0;
          longest = std::max(longest, now);
        }
        return longest;
      };
      b.border_px = std::max(std::max(line(0, 0, 1, 0, w), line(0, h - 1, 1, 0, w)),
                             std::max(line(0, 0, 0, 1, h), line(w - 1, 0, 0, 1, h)));
      blobs.push_back(b);
    }
  }
  return blobs;
}

// Random images of widths around the vector and word sizes (the pixels are read 16, 32 or 64 at
// a time, with a shifted last block), with rows repeated, in a strided view: the same blobs as
// the flood fill.
TEST(Labelling, MatchesAFloodFillOnRandomImagesOfEveryWidthClass) {
  std::mt19937 rng(7);
  for (const int width : {1, 2, 15, 16, 17, 31, 32, 33, 63, 64, 65, 100, 127, 128, 129, 619}) {
    for (const double density : {0.2, 0.5, 0.8}) {
      const int height = 12;
      const int stride = width + 5;
      std::vector<std::uint8_t> buffer(static_cast<std::size_t>(stride) * height + 8, 255);
      const GrayView view(buffer.data() + 3, width, height, stride);
      std::bernoulli_distribution on(density);
      std::bernoulli_distribution repeat(0.4);  // a row like the one above (rectangles' insides)
      for (int y = 0; y < height; ++y) {
        const bool again = y > 0 && repeat(rng);
        for (int x = 0; x < width; ++x) view(x, y) = again ? view(x, y - 1) : on(rng) ? 200 : 30;
      }
      for (const bool bright : {true, false}) {
        LabellingWorkspace ws(width, height, 100000);
        ASSERT_EQ(label_blobs(view, 100, bright ? Polarity::bright : Polarity::dark, ws),
                  LabelStatus::ok);
        const std::vector<Blob> expected = flood_fill_blobs(view, 100, bright);
        const auto blobs = ws.blobs();
        ASSERT_EQ(blobs.size(), expected.size()) << "width " << width << " density " << density;
        for (std::size_t i = 0; i < expected.size(); ++i) {
          const std::string where = "width " + std::to_string(width) + ", blob " +
                                    std::to_string(i) + (bright ? ", bright" : ", dark");
          EXPECT_EQ(blobs[i].box.x, expected[i].box.x) << where;
          EXPECT_EQ(blobs[i].box.y, expected[i].box.y) << where;
          EXPECT_EQ(blobs[i].box.width, expected[i].box.width) << where;
          EXPECT_EQ(blobs[i].box.height, expected[i].box.height) << where;
          EXPECT_EQ(blobs[i].area_px, expected[i].area_px) << where;
          EXPECT_EQ(blobs[i].border_px, expected[i].border_px) << where;
        }
      }
    }
  }
}

// Thresholds that vary along and across the rows.
class Pattern final : public RowThresholds {
 public:
  explicit Pattern(int width) : width_(width) {}
  void fill(int y, std::uint8_t* out) const noexcept override {
    for (int x = 0; x < width_; ++x) out[x] = static_cast<std::uint8_t>(at(x, y));
  }
  [[nodiscard]] static int at(int x, int y) { return (x * 37 + y * 101) % 256; }

 private:
  int width_;
};

TEST(Labelling, AThresholdPerPixelLabelsAsTheImageThresholdedPixelByPixel) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> grey(0, 255);
  for (const int width : {1, 15, 16, 17, 63, 64, 65, 129, 619}) {
    const int height = 12;
    Image image(width, height);
    Image binary(width, height);  // g > threshold as 200, else 30
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        const int g = grey(rng);
        image.view()(x, y) = static_cast<std::uint8_t>(g);
        binary.view()(x, y) = g > Pattern::at(x, y) ? 200 : 30;
      }
    }
    for (const bool bright : {true, false}) {
      LabellingWorkspace ws(width, height, 100000);
      const Polarity polarity = bright ? Polarity::bright : Polarity::dark;
      ASSERT_EQ(label_blobs(image.view(), Pattern(width), polarity, ws), LabelStatus::ok);
      const std::vector<Blob> expected = flood_fill_blobs(binary.view(), 100, bright);
      const auto blobs = ws.blobs();
      ASSERT_EQ(blobs.size(), expected.size()) << "width " << width;
      for (std::size_t i = 0; i < expected.size(); ++i) {
        const std::string where = "width " + std::to_string(width) + ", blob " + std::to_string(i) +
                                  (bright ? ", bright" : ", dark");
        EXPECT_EQ(blobs[i].box.x, expected[i].box.x) << where;
        EXPECT_EQ(blobs[i].box.y, expected[i].box.y) << where;
        EXPECT_EQ(blobs[i].box.width, expected[i].box.width) << where;
        EXPECT_EQ(blobs[i].area_px, expected[i].area_px) << where;
      }
    }
  }
}

}  // namespace
}  // namespace kiloservo::detect
