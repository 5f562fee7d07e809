// The typed Lie-group suite (lie_group_suite.hpp) for lie::SE2.
#include "lie_group_suite.hpp"

INSTANTIATE_TYPED_TEST_SUITE_P(SE2, LieGroup, ::testing::Types<liesvf::lie::SE2>);
