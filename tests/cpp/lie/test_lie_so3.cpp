// The typed Lie-group suite (lie_group_suite.hpp) for lie::SO3.
#include "lie_group_suite.hpp"

INSTANTIATE_TYPED_TEST_SUITE_P(SO3, LieGroup, ::testing::Types<liesvf::lie::SO3>);
