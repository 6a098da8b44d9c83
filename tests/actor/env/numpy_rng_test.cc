#include "actor/env/numpy_rng.h"

#include <gtest/gtest.h>

#include <vector>

namespace macmappo::actor::env {
namespace {

// numpy: np.random.default_rng(0).uniform(-1, 1, 4) begins with the golden simple.json episode 0
// positions (agent then landmark), which this reproduces.
TEST(NumpyRngTest, UniformMatchesNumpyForSeedZero) {
  NumpyRng rng(0);
  EXPECT_EQ(rng.Uniform(-1, 1), 0.2739233746429086);
  EXPECT_EQ(rng.Uniform(-1, 1), -0.4604265724722594);
  EXPECT_EQ(rng.Uniform(-1, 1), -0.9180529521276106);
  EXPECT_EQ(rng.Uniform(-1, 1), -0.9669447289429418);
}

TEST(NumpyRngTest, TwoBoundedDrawsShareOneWord) {
  // a 32-bit draw buffers the high half of a 64-bit output for the next 32-bit request
  NumpyRng a(5), b(5);
  a.NextUint32();
  a.NextUint32();
  b.NextUint64();
  EXPECT_EQ(a.NextUint64(), b.NextUint64());
}

TEST(NumpyRngTest, IntegersStayInRangeAndCoverIt) {
  NumpyRng rng(9);
  std::vector<int> counts(3, 0);
  for (int i = 0; i < 3000; ++i) {
    const uint32_t v = rng.Integers(3);
    ASSERT_LT(v, 3u);
    ++counts[v];
  }
  for (int c : counts) EXPECT_GT(c, 800);
}

TEST(NumpyRngTest, ReseedRestartsTheStream) {
  NumpyRng rng(123);
  const uint64_t first = rng.NextUint64();
  rng.NextUint32();
  rng.Seed(123);
  EXPECT_EQ(rng.NextUint64(), first);
}

}  // namespace
}  // namespace macmappo::actor::env
