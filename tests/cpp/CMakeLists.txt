include(GoogleTest)
add_executable(poredry_tests
  test_geometry.cpp
  test_network.cpp
  test_dump_reader.cpp
  test_network_h5.cpp
  test_drying.cpp
  test_forces.cpp
  test_extremes.cpp
)
target_link_libraries(poredry_tests PRIVATE poredry_core GTest::gtest_main)
target_compile_definitions(poredry_tests PRIVATE POREDRY_TEST_FIXTURES="${CMAKE_SOURCE_DIR}/tests/fixtures")
gtest_discover_tests(poredry_tests DISCOVERY_TIMEOUT 60)

# LIGGGHTS coupling tests: their own main (MPI), serially and on 2 ranks
add_executable(poredry_liggghts_tests test_liggghts.cpp)
target_link_libraries(poredry_liggghts_tests PRIVATE poredry_liggghts GTest::gtest MPI::MPI_CXX)
target_compile_definitions(poredry_liggghts_tests PRIVATE POREDRY_TEST_FIXTURES="${CMAKE_SOURCE_DIR}/tests/fixtures")
add_test(NAME liggghts_serial COMMAND poredry_liggghts_tests)
add_test(NAME liggghts_mpi2 COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} 2 --allow-run-as-root --oversubscribe
         $<TARGET_FILE:poredry_liggghts_tests>)
set_tests_properties(liggghts_mpi2 PROPERTIES PROCESSORS 2)
