// SPDX-License-Identifier: Apache-2.0
// dfx::median against its definition on hand-counted lists.
#include <gtest/gtest.h>

#include <dfx/statistics.h>

TEST(Statistics, MedianOddEvenEmpty)
{
    EXPECT_EQ(dfx::median({ 3, 1, 2 }), 2.0);
    EXPECT_EQ(dfx::median({ 4, 1, 3, 2 }), 2.5);
    EXPECT_EQ(dfx::median({ 5, 5, 1, 9, 5 }), 5.0);
    EXPECT_EQ(dfx::median({ 7 }), 7.0);
    EXPECT_EQ(dfx::median({}), 0.0);
}
