// expect_invalid(call, fragment): the call must throw std::invalid_argument whose message
// contains `fragment` (the argument's name and the problem), shared by the C++ tests.
#pragma once

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace blendcore::test_support {

template <typename Call>
void expect_invalid(Call&& call, const std::string& fragment) {
  try {
    call();
    ADD_FAILURE() << "no exception; expected one containing: " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
        << "message: " << e.what() << "\nexpected to contain: " << fragment;
  }
}

}  // namespace blendcore::test_support
