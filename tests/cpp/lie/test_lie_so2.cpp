// The typed Lie-group suite (lie_group_suite.hpp) for lie::SO2.
#include "lie_group_suite.hpp"

INSTANTIATE_TYPED_TEST_SUITE_P(SO2, LieGroup, ::testing::Types<liesvf::lie::SO2>);
