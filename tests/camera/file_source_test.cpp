// SPDX-License-Identifier: MIT
#include "kiloservo/camera/file_source.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "kiloservo/io/image_file.hpp"

namespace kiloservo::camera {
namespace {

std::filesystem::path temp_dir(const char* name) {
  auto d = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

TEST(FileSource, PlaysTheImagesInNameOrderAtTheFrameRate) {
  const auto dir = temp_dir("kiloservo_file_source_order");
  for (int i : {2, 0, 1}) {
    Image im(8, 4);
    std::fill(im.pixels().begin(), im.pixels().end(), static_cast<std::uint8_t>(10 * i));
    std::string name = "f";
    name += std::to_string(i);
    name += ".pgm";
    ASSERT_TRUE(io::write_image((dir / name).string(), im.view()));
  }
  auto src = FileSource::create((dir / "f*.pgm").string(), 500.0);
  ASSERT_TRUE(src) << src.error().what();
  ASSERT_TRUE((*src)->start());
  Frame f;
  double first_s = 0.0;
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ((*src)->next(f, 1.0), FrameStatus::kOk);
    EXPECT_EQ(f.frame_id, static_cast<std::uint64_t>(i));
    EXPECT_EQ(f.image(0, 0), 10 * i);
    if (i == 0) first_s = f.exposure_s;
    EXPECT_NEAR(f.exposure_s - first_s, i * 2e-3, 1e-9);
    (*src)->release();
  }
  EXPECT_EQ((*src)->next(f, 1.0), FrameStatus::kClosed);
  EXPECT_EQ((*src)->counters().frames, 3u);
}

TEST(FileSource, ReportsNoMatchAndMixedSizes) {
  const auto dir = temp_dir("kiloservo_file_source_bad");
  auto none = FileSource::create((dir / "*.png").string(), 1000.0);
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().what().find("no file matches"), std::string::npos);
  ASSERT_TRUE(io::write_image((dir / "a.pgm").string(), Image(8, 4).view()));
  ASSERT_TRUE(io::write_image((dir / "b.pgm").string(), Image(9, 4).view()));
  auto mixed = FileSource::create((dir / "*.pgm").string(), 1000.0);
  ASSERT_FALSE(mixed);
  EXPECT_NE(mixed.error().what().find("must be that of the first image"), std::string::npos);
}

}  // namespace
}  // namespace kiloservo::camera
