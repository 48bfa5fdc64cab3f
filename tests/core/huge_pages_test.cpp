#include "softankle/core/huge_pages.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <new>
#include <vector>

using namespace softankle;

TEST(HugePages, LargeBlocksAreAlignedToTheHugePageAndUsable) {
  HugePageAllocator<double> a;
  const std::size_t n = 3 * kHugePageBytes / sizeof(double) + 17;  // not a multiple of the huge page
  double* p = a.allocate(n);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % kHugePageBytes, 0u);
  for (std::size_t i = 0; i < n; ++i) p[i] = static_cast<double>(i);
  double sum = 0.0;
  for (std::size_t i = 0; i < n; i += 4096) sum += p[i];
  EXPECT_GT(sum, 0.0);
  EXPECT_EQ(p[n - 1], static_cast<double>(n - 1));
  a.deallocate(p, n);
}

TEST(HugePages, SmallBlocksKeepTheirTypesAlignment) {
  struct alignas(64) Wide {
    double v[8];
  };
  HugePageAllocator<Wide> a;
  Wide* p = a.allocate(3);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % 64, 0u);
  p[2].v[7] = 1.0;
  a.deallocate(p, 3);
}

TEST(HugePages, AnOverflowingCountIsBadArrayNewLength) {
  HugePageAllocator<double> a;
  EXPECT_THROW((void)a.allocate(std::numeric_limits<std::size_t>::max() / 4), std::bad_array_new_length);
}

TEST(HugePages, AVectorGrowsAcrossTheThresholdAndKeepsItsContents) {
  std::vector<int, HugePageAllocator<int>> v;
  const int n = static_cast<int>(kHugePageBytes / sizeof(int)) * 2;
  for (int i = 0; i < n; ++i) v.push_back(i);  // reallocates from small blocks into huge-page blocks
  for (int i = 0; i < n; i += 1000) ASSERT_EQ(v[static_cast<std::size_t>(i)], i);
  std::vector<int, HugePageAllocator<int>> w = v;
  EXPECT_EQ(w, v);
  v.clear();
  v.shrink_to_fit();
  EXPECT_EQ(w.back(), n - 1);
}
