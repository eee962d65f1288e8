// SPDX-License-Identifier: MIT
#include "kiloservo/detect/detection_format.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace kiloservo::detect {
namespace {

std::vector<ImageDetections> sample() {
  Feature f;
  f.centre_px = {12.5, 3.25};
  f.box = {1, 2, 30, 10};
  f.quality_px = 0.0123;
  f.width_px = 29.5;
  Feature g = f;
  g.blur_px = 0.75;
  return {{"a.png", DetectStatus::ok, 120, Polarity::bright, {f, g}, 150.5, 9.5},
          {"b,c.png", DetectStatus::ok, 90, Polarity::dark, {f}, 3.0, 2.5}};
}

TEST(DetectionFormat, CsvHasDesignsHeaderAndOneLinePerFeature) {
  const auto images = sample();
  EXPECT_EQ(detections_csv(images),
            "image,index,x,y,width,height,quality\n"
            "a.png,0,12.5000,3.2500,30,10,0.0123\n"
            "a.png,1,12.5000,3.2500,30,10,0.0123\n"
            "\"b,c.png\",0,12.5000,3.2500,30,10,0.0123\n");
}

TEST(DetectionFormat, JsonHoldsEveryFieldAndParses) {
  const auto images = sample();
  const auto j = nlohmann::json::parse(detections_json(images, Method::edge_fit));
  EXPECT_EQ(j["method"], "edge-fit");
  ASSERT_EQ(j["images"].size(), 2u);
  EXPECT_EQ(j["images"][1]["image"], "b,c.png");
  EXPECT_EQ(j["images"][1]["polarity"], "dark");
  const auto& f = j["images"][0]["features"][1];
  EXPECT_EQ(f["index"], 1);
  EXPECT_DOUBLE_EQ(f["x"].get<double>(), 12.5);
  EXPECT_EQ(f["box"]["y"], 2);
  EXPECT_DOUBLE_EQ(f["width_px"].get<double>(), 29.5);
  EXPECT_DOUBLE_EQ(f["blur_px"].get<double>(), 0.75);
  EXPECT_TRUE(j["images"][0]["features"][0]["blur_px"].is_null());  // not measured: NaN
  EXPECT_DOUBLE_EQ(j["images"][0]["contrast_grey"].get<double>(), 150.5);
  EXPECT_DOUBLE_EQ(j["images"][1]["separation"].get<double>(), 2.5);
}

}  // namespace
}  // namespace kiloservo::detect
