// The weights blob the learner broadcasts: round trips, and every malformed blob is refused.
#include "common/weights_blob.h"

#include <gtest/gtest.h>

#include <cstring>
#include <stdexcept>

namespace macmappo::common {
namespace {

WeightsBlob Blob() {
  WeightsBlob b;
  b.version = 12;
  b.roles = {"good", "empty", "adversary"};
  b.params = {{0.5f, -1.25f, 3.0f}, {}, {7.0f}};
  return b;
}

TEST(WeightsBlobTest, RoundTripsIncludingARoleWithoutParameters) {
  const WeightsBlob b = Blob();
  const WeightsBlob r = WeightsBlob::Parse(b.Serialize());
  EXPECT_EQ(r.version, 12);
  EXPECT_EQ(r.roles, b.roles);
  EXPECT_EQ(r.params, b.params);
  // 4 magic + 8 version + 4 roles + per role (4 + name + 8 + 4 per float)
  EXPECT_EQ(b.Serialize().size(), 4u + 8 + 4 + (4 + 4 + 8 + 12) + (4 + 5 + 8) + (4 + 9 + 8 + 4));
}

TEST(WeightsBlobTest, MalformedBlobsAreRefused) {
  const std::string good = Blob().Serialize();
  const auto why = [](const std::string& bytes) {
    try {
      WeightsBlob::Parse(bytes);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_NE(why("MMW2" + good.substr(4)).find("magic"), std::string::npos);
  EXPECT_NE(why(good.substr(0, good.size() - 1)).find("truncated"), std::string::npos);
  EXPECT_NE(why(good + "x").find("trailing"), std::string::npos);
  std::string many_roles = good;
  const uint32_t n = 1u << 30;
  std::memcpy(many_roles.data() + 12, &n, 4);
  EXPECT_NE(why(many_roles).find("roles"), std::string::npos);
  std::string huge_count = good;
  const uint64_t count = uint64_t{1} << 60;  // role "good": its float count follows its name
  std::memcpy(huge_count.data() + 16 + 4 + 4, &count, 8);
  EXPECT_NE(why(huge_count).find("truncated"), std::string::npos);
}

}  // namespace
}  // namespace macmappo::common
