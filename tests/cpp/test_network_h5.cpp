// The network file round-trips exactly, and a bad file gives a message naming it.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "poredry/error.hpp"
#include "poredry/io.hpp"
#include "poredry/network.hpp"
#include "test_util.hpp"

using namespace poredry;

TEST(NetworkH5, RoundTripIsExact) {
  auto ps = fixtures::random_packing(150, 1e-4, 2e-4, 2e-3, 21, 0.0);
  Network net = build_network(ps, {});
  auto path = (std::filesystem::temp_directory_path() / "poredry_roundtrip.h5").string();
  io::write_network_h5(path, net);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  Network back = io::read_network_h5(path);
  ASSERT_EQ(back.n_pores(), net.n_pores());
  ASSERT_EQ(back.n_throats(), net.n_throats());
  EXPECT_EQ(back.pore_volume, net.pore_volume);
  EXPECT_EQ(back.pore_centre, net.pore_centre);
  EXPECT_EQ(back.pore_spheres, net.pore_spheres);
  EXPECT_EQ(back.pore_surface, net.pore_surface);
  EXPECT_EQ(back.pore_walls, net.pore_walls);
  EXPECT_EQ(back.pore_surface_area, net.pore_surface_area);
  EXPECT_EQ(back.pore_surface_distance, net.pore_surface_distance);
  EXPECT_EQ(back.pore_surface_entry_pressure, net.pore_surface_entry_pressure);
  EXPECT_EQ(back.throat_conns, net.throat_conns);
  EXPECT_EQ(back.throat_area, net.throat_area);
  EXPECT_EQ(back.throat_radius, net.throat_radius);
  EXPECT_EQ(back.throat_length, net.throat_length);
  EXPECT_EQ(back.throat_entry_pressure, net.throat_entry_pressure);
  EXPECT_EQ(back.hull_volume, net.hull_volume);
  EXPECT_EQ(back.solid_volume, net.solid_volume);
  EXPECT_EQ(back.box_hi, net.box_hi);
}

TEST(NetworkH5, NotAnHdf5File) {
  auto path = (std::filesystem::temp_directory_path() / "poredry_not.h5").string();
  std::ofstream(path) << "hello";
  try {
    io::read_network_h5(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": not an HDF5 file"), std::string::npos) << e.what();
  }
}
