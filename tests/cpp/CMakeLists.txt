include(GoogleTest)
add_executable(poredry_tests
  test_geometry.cpp
  test_network.cpp
  test_dump_reader.cpp
  test_network_h5.cpp
  test_drying.cpp
  test_forces.cpp
  test_extremes.cpp
  test_physics.cpp
  test_coupling.cpp
)
target_link_libraries(poredry_tests PRIVATE poredry_core GTest::gtest_main)
# the drying's private headers (its solvers, its test switches)
target_include_directories(poredry_tests PRIVATE ${CMAKE_SOURCE_DIR}/coupler/src/drying)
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

# The bad-input corpus read by the dump reader and the config parser compiled with ASan and
# UBSan (their objects come first, so the library's uninstrumented copies are not linked).
add_executable(poredry_sanitized_readers test_bad_inputs.cpp
  ${CMAKE_SOURCE_DIR}/coupler/src/particles/dump_reader.cpp
  ${CMAKE_SOURCE_DIR}/coupler/src/particles/particle_set.cpp
  ${CMAKE_SOURCE_DIR}/coupler/src/common/files.cpp
  ${CMAKE_SOURCE_DIR}/coupler/src/network/network.cpp
  ${CMAKE_SOURCE_DIR}/coupler/src/io/network_h5.cpp
  ${CMAKE_SOURCE_DIR}/coupler/src/io/config.cpp)
target_include_directories(poredry_sanitized_readers PRIVATE ${TOMLPLUSPLUS_INCLUDE_DIR})
set(POREDRY_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
target_compile_options(poredry_sanitized_readers PRIVATE ${POREDRY_SANITIZE_FLAGS})
target_link_options(poredry_sanitized_readers PRIVATE -fsanitize=address,undefined)
target_link_libraries(poredry_sanitized_readers PRIVATE poredry_core GTest::gtest_main)
target_compile_definitions(poredry_sanitized_readers PRIVATE POREDRY_TEST_FIXTURES="${CMAKE_SOURCE_DIR}/tests/fixtures"
  POREDRY_BAD_INPUTS="${CMAKE_SOURCE_DIR}/tests/bad_inputs")
add_test(NAME sanitized_readers COMMAND poredry_sanitized_readers)
set_tests_properties(sanitized_readers PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
