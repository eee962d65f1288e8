// SPDX-License-Identifier: MIT
#include "kiloservo/io/image_file.hpp"

#include <gtest/gtest.h>
#include <png.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "kiloservo/io/pgm.hpp"
#include "kiloservo/io/png.hpp"

namespace kiloservo::io {
namespace {

namespace fs = std::filesystem;

class ImageFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("kiloservo_io_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  void write_bytes(const std::string& name, const std::string& bytes) const {
    std::ofstream(path(name), std::ios::binary) << bytes;
  }
  std::size_t files_in_dir() const {
    return static_cast<std::size_t>(
        std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}));
  }
  fs::path dir_;
};

Image gradient(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x)
      img.view()(x, y) = static_cast<std::uint8_t>((x * 7 + y * 13) & 0xff);
  }
  return img;
}

bool same(ConstGrayView a, ConstGrayView b) {
  if (a.width() != b.width() || a.height() != b.height()) return false;
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      if (a(x, y) != b(x, y)) return false;
    }
  }
  return true;
}

TEST_F(ImageFile, PgmRoundTripKeepsEveryPixel) {
  const Image img = gradient(37, 11);
  ASSERT_TRUE(write_image(path("a.pgm"), img.view(), "two\nlines"));
  auto back = read_image(path("a.pgm"));
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_TRUE(same(back->view(), img.view()));
}

TEST_F(ImageFile, PngRoundTripKeepsEveryPixel) {
  const Image img = gradient(619, 75);
  ASSERT_TRUE(write_image(path("a.png"), img.view()));
  auto back = read_image(path("a.png"));
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_TRUE(same(back->view(), img.view()));
}

TEST_F(ImageFile, WritesAStridedSubView) {
  Image big = gradient(50, 40);
  const ConstGrayView sub = ConstGrayView(big.view()).sub(5, 7, 20, 9);
  for (const char* name : {"s.pgm", "s.png"}) {
    ASSERT_TRUE(write_image(path(name), sub));
    auto back = read_image(path(name));
    ASSERT_TRUE(back);
    EXPECT_TRUE(same(back->view(), sub)) << name;
  }
}

TEST_F(ImageFile, ReadsByContentNotByName) {
  const Image img = gradient(8, 8);
  ASSERT_TRUE(write_image(path("a.png"), img.view()));
  fs::rename(path("a.png"), path("really_a_png.pgm"));
  auto back = read_image(path("really_a_png.pgm"));
  ASSERT_TRUE(back);
  EXPECT_TRUE(same(back->view(), img.view()));
}

TEST_F(ImageFile, PgmHeaderCommentsAndWhitespaceAreAccepted) {
  write_bytes("c.pgm",
              std::string("P5\n# a comment\n 3 # width\n2\n# maxval next\n255\n") + "abcdef");
  auto img = read_image(path("c.pgm"));
  ASSERT_TRUE(img) << img.error().what();
  EXPECT_EQ(img->width(), 3);
  EXPECT_EQ(img->view()(2, 1), 'f');
}

struct BadCase {
  const char* name;
  std::string bytes;
  const char* message;
};

TEST_F(ImageFile, BadFilesGetAClearErrorNamingFileAndRule) {
  const BadCase cases[] = {
      {"magic.pgm", "P2\n2 2\n255\n1 2 3 4",
       "Netpbm type 'P2': only binary 8-bit greyscale PGM ('P5') is supported"},
      {"truncated.pgm", "P5\n4 4\n255\nabc", "PGM data is truncated: 3 of 16 pixel bytes present"},
      {"maxval.pgm", "P5\n2 2\n65535\n12345678",
       "PGM maxval is 65535: only 8-bit (255) is supported"},
      {"zero.pgm", "P5\n0 5\n255\n", "PGM size 0 x 5: width and height must be at least 1"},
      {"huge.pgm", "P5\n100000 100000\n255\n", "exceeds the limit of 16384 px a side"},
      {"header.pgm", "P5\n12", "PGM header is incomplete"},
      {"extra.pgm", "P5\n1 1\n255\nab", "1 bytes after the pixel data"},
      {"empty.png", "", "the file is empty"},
      {"text.png", "hello, world", "not an image kiloservo reads"},
      {"broken.png", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16), "unreadable PNG"},
  };
  for (const auto& c : cases) {
    write_bytes(c.name, c.bytes);
    auto img = read_image(path(c.name));
    ASSERT_FALSE(img.has_value()) << c.name;
    const std::string msg = img.error().what();
    EXPECT_NE(msg.find(path(c.name)), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.message), std::string::npos) << c.name << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
  }
}

TEST_F(ImageFile, MissingFileIsAnError) {
  auto img = read_image(path("nope.png"));
  ASSERT_FALSE(img);
  EXPECT_NE(img.error().what().find("cannot open"), std::string::npos);
}

// A 16-bit greyscale and an RGB PNG, written with libpng's simplified API here.
std::string png_with_format(unsigned format, int w, int h) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(w);
  image.height = static_cast<png_uint_32>(h);
  image.format = format;
  std::vector<std::uint8_t> pixels(PNG_IMAGE_SIZE(image), 100);
  png_alloc_size_t size = 0;
  png_image_write_get_memory_size(image, size, 0, pixels.data(), 0, nullptr);
  std::string out(size, '\0');
  png_image_write_to_memory(&image, out.data(), &size, 0, pixels.data(), 0, nullptr);
  out.resize(size);
  return out;
}

TEST_F(ImageFile, SixteenBitAndColourPngsAreRejected) {
  write_bytes("16.png", png_with_format(PNG_FORMAT_LINEAR_Y, 4, 4));
  auto a = read_image(path("16.png"));
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().what().find("PNG is 16-bit: only 8-bit greyscale is supported"),
            std::string::npos);
  write_bytes("rgb.png", png_with_format(PNG_FORMAT_RGB, 4, 4));
  auto b = read_image(path("rgb.png"));
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().what().find("colour"), std::string::npos);
}

TEST_F(ImageFile, FailedWriteLeavesNoFileBehind) {
  const Image img = gradient(4, 4);
  EXPECT_FALSE(write_image(path("a.bmp"), img.view()));
  EXPECT_FALSE(write_image(path("no_such_dir/a.png"), img.view()));
  EXPECT_EQ(files_in_dir(), 0U);
}

TEST_F(ImageFile, WriteReplacesAnExistingFileWhole) {
  ASSERT_TRUE(write_image(path("a.pgm"), gradient(4, 4).view()));
  ASSERT_TRUE(write_image(path("a.pgm"), gradient(9, 3).view()));
  auto back = read_image(path("a.pgm"));
  ASSERT_TRUE(back);
  EXPECT_EQ(back->width(), 9);
  EXPECT_EQ(files_in_dir(), 1U);
}

}  // namespace
}  // namespace kiloservo::io
