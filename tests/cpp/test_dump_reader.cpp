// The dump reader on a good file and on every malformed case: the message names the file,
// the line and the problem.
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "poredry/error.hpp"
#include "poredry/particles.hpp"

using namespace poredry;

namespace {

std::string write_file(const std::string& name, const std::string& text) {
  auto dir = std::filesystem::temp_directory_path() / "poredry_dump_tests";
  std::filesystem::create_directories(dir);
  auto path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

const char* kHeader =
    "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff ff ff\n0 1e-3\n0 2e-3\n-1e-3 1e-3\n";

std::string frame(int step, const std::string& atoms_header, const std::string& rows) {
  std::string h = kHeader;
  h.replace(h.find("{step}"), 6, std::to_string(step));
  return h + atoms_header + "\n" + rows;
}

const std::string kGoodRows = "3 1 5e-4 1e-3 0 1e-4\n1 2 1e-4 2e-4 3e-4 5e-5\n2 1 9e-4 1.9e-3 -9e-4 7.5e-5\n";

// Expects read_dump to throw an error whose message contains every fragment.
void expect_error(const std::string& path, std::initializer_list<std::string> fragments, int frame_index = -1) {
  try {
    read_dump(path, frame_index);
    FAIL() << "no error for " << path;
  } catch (const Error& e) {
    std::string msg = e.what();
    for (const auto& f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << "message: " << msg << "\nmissing: " << f;
  }
}

}  // namespace

TEST(DumpReader, ReadsColumnsInAnyOrderAndTheLastFrame) {
  std::string text = frame(0, "ITEM: ATOMS id type x y z radius", kGoodRows) +
                     frame(100, "ITEM: ATOMS radius z y x type id",
                           "1e-4 0 1e-3 5e-4 1 3\n5e-5 3e-4 2e-4 1e-4 2 1\n7.5e-5 -9e-4 1.9e-3 9e-4 1 2\n");
  auto path = write_file("good.dump", text);
  EXPECT_EQ(count_dump_frames(path), 2);
  ParticleSet last = read_dump(path);
  ParticleSet first = read_dump(path, 0);
  EXPECT_EQ(last.timestep, 100);
  EXPECT_EQ(first.timestep, 0);
  ASSERT_EQ(last.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(last.id[i], first.id[i]);
    EXPECT_EQ(last.radius[i], first.radius[i]);
    for (int d = 0; d < 3; ++d) EXPECT_EQ(last.centre[i][d], first.centre[i][d]);
  }
  EXPECT_EQ(last.id[1], 1);
  EXPECT_DOUBLE_EQ(last.centre[1][2], 3e-4);
  EXPECT_DOUBLE_EQ(last.radius[1], 5e-5);
  EXPECT_EQ(last.type[1], 2);
  EXPECT_DOUBLE_EQ(last.box_lo[2], -1e-3);
  EXPECT_DOUBLE_EQ(last.box_hi[1], 2e-3);
}

TEST(DumpReader, ScaledCoordinatesAndDiameters) {
  auto path = write_file("scaled.dump", frame(0, "ITEM: ATOMS id xs ys zs diameter", "1 0.5 0.5 0.5 2e-4\n2 0 0 0 1e-4\n3 1 1 1 1e-4\n"));
  ParticleSet ps = read_dump(path);
  EXPECT_DOUBLE_EQ(ps.centre[0][0], 5e-4);
  EXPECT_DOUBLE_EQ(ps.centre[0][1], 1e-3);
  EXPECT_DOUBLE_EQ(ps.centre[0][2], 0.0);
  EXPECT_DOUBLE_EQ(ps.radius[0], 1e-4);
}

TEST(DumpReader, MissingColumn) {
  auto path = write_file("nocol.dump", frame(0, "ITEM: ATOMS id type x y z", "3 1 0 0 0\n1 1 0 0 0\n2 1 0 0 0\n"));
  expect_error(path, {path + ":9:", "missing column 'radius'"});
}

TEST(DumpReader, NonNumericField) {
  auto path = write_file("nan.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 1e-4\n1 1 0 abc 0 1e-4\n2 1 0 0 0 1e-4\n"));
  expect_error(path, {path + ":11:", "'abc' is not a finite number"});
}

TEST(DumpReader, NegativeOrZeroRadius) {
  auto neg = write_file("neg.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 1e-4\n1 1 0 0 0 -1e-4\n2 1 0 0 0 1e-4\n"));
  expect_error(neg, {neg + ":11:", "atom 1 has radius -0.0001", "must be positive"});
  auto zero = write_file("zero.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 0\n1 1 0 0 0 1e-4\n2 1 0 0 0 1e-4\n"));
  expect_error(zero, {zero + ":10:", "radius 0"});
}

TEST(DumpReader, DuplicateId) {
  auto path = write_file("dup.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 1e-4\n1 1 0 0 0 1e-4\n3 1 0 0 0 1e-4\n"));
  expect_error(path, {path + ":12:", "duplicate atom id 3"});
}

TEST(DumpReader, TruncatedSnapshot) {
  auto path = write_file("trunc.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 1e-4\n1 1 0 0 0 1e-4\n"));
  expect_error(path, {path + ":12:", "truncated"});
  // a frame cut short by the next frame's header
  auto cut = write_file("cut.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 1e-4\n") +
                                        frame(1, "ITEM: ATOMS id type x y z radius", kGoodRows));
  expect_error(cut, {cut + ":11:", "truncated snapshot: 1 atom lines found, the header says 3"}, 0);
}

TEST(DumpReader, WrongFieldCount) {
  auto path = write_file("fields.dump", frame(0, "ITEM: ATOMS id type x y z radius", "3 1 0 0 0 1e-4\n1 1 0 0 1e-4\n2 1 0 0 0 1e-4\n"));
  expect_error(path, {path + ":11:", "5 fields, the ATOMS header has 6 columns"});
}

TEST(DumpReader, EmptyFileAndMissingFile) {
  auto path = write_file("empty.dump", "");
  expect_error(path, {path + ":1:", "empty file"});
  expect_error("/nonexistent/poredry.dump", {"/nonexistent/poredry.dump", "cannot open"});
}

TEST(DumpReader, EmptyBoxAndFrameOutOfRange) {
  std::string text = frame(0, "ITEM: ATOMS id type x y z radius", kGoodRows);
  text.replace(text.find("0 2e-3"), 6, "2e-3 2e-3");
  auto path = write_file("box.dump", text);
  expect_error(path, {path + ":7:", "empty box: y bound"});
  auto good = write_file("one.dump", frame(0, "ITEM: ATOMS id type x y z radius", kGoodRows));
  expect_error(good, {"frame 3 requested but the dump has 1 snapshot"}, 3);
}
