cmake_minimum_required(VERSION 3.20)
project(poredry VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# ---- dependencies (Debian packages; see scripts/setup.sh) -------------------------------
find_package(MPI REQUIRED COMPONENTS C CXX)
find_package(CGAL REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 CONFIG QUIET)
find_package(nlohmann_json 3 REQUIRED)
find_package(GTest REQUIRED)

# CHOLMOD and UMFPACK (SuiteSparse 5.12) ship no CMake config.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(UMFPACK_LIBRARY umfpack REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
# hypre (algebraic multigrid for the approximate modes' full solves) ships no CMake config either.
find_path(HYPRE_INCLUDE_DIR HYPRE.h PATH_SUFFIXES hypre REQUIRED)
find_library(HYPRE_LIBRARY HYPRE REQUIRED)
add_library(poredry_cholmod INTERFACE)
target_include_directories(poredry_cholmod INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(poredry_cholmod INTERFACE ${CHOLMOD_LIBRARY} ${UMFPACK_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})

# LIGGGHTS ships neither a CMake config nor pkg-config. Its header folder holds error.h and
# memory.h, which shadow the C library's: put the *parent* on the include path and include
# <liggghts/...>.
find_path(LIGGGHTS_HEADER_PARENT liggghts/fix_external.h REQUIRED)
find_library(LIGGGHTS_LIBRARY liggghts REQUIRED)

# toml++ and CLI11 are header-only; older Debian packages lack a config file.
find_path(TOMLPLUSPLUS_INCLUDE_DIR toml++/toml.h REQUIRED)
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)

# ---- the library: one folder per stage --------------------------------------------------
add_library(poredry_core
  coupler/src/common/files.cpp
  coupler/src/particles/dump_reader.cpp
  coupler/src/particles/size_distribution.cpp
  coupler/src/particles/particle_set.cpp
  coupler/src/particles/packing_stats.cpp
  coupler/src/network/geometry.cpp
  coupler/src/network/constriction.cpp
  coupler/src/network/network.cpp
  coupler/src/network/network_builder.cpp
  coupler/src/graph/graph.cpp
  coupler/src/drying/boundary_layer.cpp
  coupler/src/drying/drying.cpp
  coupler/src/drying/checkpoint.cpp
  coupler/src/drying/clusters.cpp
  coupler/src/drying/interface.cpp
  coupler/src/drying/drainage.cpp
  coupler/src/drying/viscous.cpp
  coupler/src/drying/liquid_factor.cpp
  coupler/src/drying/vapour_field.cpp
  coupler/src/drying/options.cpp
  coupler/src/drying/scene.cpp
  coupler/src/drying/vapour_solver.cpp
  coupler/src/drying/amg_solver.cpp
  coupler/src/drying/water.cpp
  coupler/src/drying/heat.cpp
  coupler/src/forces/capillary.cpp
  coupler/src/forces/top_pressure.cpp
  coupler/src/coupling/coupled_drying.cpp
  coupler/src/coupling/liquid_transfer.cpp
  coupler/src/coupling/mechanics.cpp
  coupler/src/coupling/top_load.cpp
  coupler/src/io/atomic_file.cpp
  coupler/src/io/config.cpp
  coupler/src/io/network_h5.cpp
  coupler/src/io/vtk.cpp
)
target_include_directories(poredry_core PUBLIC coupler/include PRIVATE ${TOMLPLUSPLUS_INCLUDE_DIR} ${HYPRE_INCLUDE_DIR})
target_link_libraries(poredry_core PUBLIC CGAL::CGAL Eigen3::Eigen HDF5::HDF5 spdlog::spdlog
  fmt::fmt nlohmann_json::nlohmann_json poredry_cholmod ${HYPRE_LIBRARY} MPI::MPI_CXX)

# Only this library sees LIGGGHTS headers.
add_library(poredry_liggghts
  coupler/src/liggghts/packing.cpp
  coupler/src/liggghts/session.cpp
  coupler/src/liggghts/session_support.cpp
)
target_include_directories(poredry_liggghts PRIVATE ${LIGGGHTS_HEADER_PARENT})
target_compile_definitions(poredry_liggghts PRIVATE LAMMPS_SMALLBIG)
target_link_libraries(poredry_liggghts PUBLIC poredry_core MPI::MPI_CXX PRIVATE ${LIGGGHTS_LIBRARY})

add_executable(poredry
  coupler/src/cli/main.cpp
  coupler/src/cli/cmd_pack.cpp
  coupler/src/cli/cmd_network.cpp
  coupler/src/cli/cmd_dry.cpp
  coupler/src/cli/cmd_couple.cpp
  coupler/src/cli/cmd_load.cpp
  coupler/src/cli/dem_session.cpp
  coupler/src/cli/run_state.cpp
)
target_include_directories(poredry PRIVATE ${CLI11_INCLUDE_DIR} coupler/src/cli)
target_link_libraries(poredry PRIVATE poredry_liggghts poredry_core MPI::MPI_CXX)
target_compile_definitions(poredry PRIVATE
  POREDRY_VERSION="${PROJECT_VERSION}"
  POREDRY_LIGGGHTS_INPUTS="${CMAKE_CURRENT_SOURCE_DIR}/liggghts_inputs")

# ---- tests -----------------------------------------------------------------------------
enable_testing()
add_subdirectory(tests/cpp)
