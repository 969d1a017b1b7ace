include(GoogleTest)
add_executable(poredry_tests
  test_geometry.cpp
)
target_link_libraries(poredry_tests PRIVATE poredry_core GTest::gtest_main)
gtest_discover_tests(poredry_tests DISCOVERY_TIMEOUT 60)
