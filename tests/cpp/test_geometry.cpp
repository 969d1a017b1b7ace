#include <gtest/gtest.h>
#include "poredry/geometry.hpp"
TEST(Placeholder, Builds) { EXPECT_EQ(1, 1); }
