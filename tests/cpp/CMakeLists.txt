include(GoogleTest)
add_executable(poredry_tests
  test_geometry.cpp
  test_network.cpp
  test_dump_reader.cpp
  test_network_h5.cpp
  test_drying.cpp
  test_forces.cpp
)
target_link_libraries(poredry_tests PRIVATE poredry_core GTest::gtest_main)
target_compile_definitions(poredry_tests PRIVATE POREDRY_TEST_FIXTURES="${CMAKE_SOURCE_DIR}/tests/fixtures")
gtest_discover_tests(poredry_tests DISCOVERY_TIMEOUT 60)
