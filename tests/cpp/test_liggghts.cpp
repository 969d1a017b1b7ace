// The LIGGGHTS coupling: the callback applies exactly the forces poredry sets, by atom tag,
// with the right sign in the time integration. Runs serially and under mpirun -np 2.
#include <mpi.h>

#include <cmath>

#include <gtest/gtest.h>

#include "poredry/liggghts.hpp"
#include "poredry/error.hpp"

using namespace poredry;

namespace {
const std::string kScript = std::string(POREDRY_TEST_FIXTURES) + "/free_particles.in";
int rank() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
}  // namespace

TEST(Liggghts, CallbackAppliesTheForcesByTag) {
  LiggghtsSession dem(MPI_COMM_WORLD, kScript, "capillary", "/dev/null", false);
  // deliberately not in tag order
  std::vector<std::int64_t> ids{3, 1, 2};
  std::vector<Vec3> f{{1e-6, -2e-6, 3e-6}, {-4e-6, 5e-6, 0.0}, {0.0, 0.0, -7e-6}};
  dem.set_forces(ids, f);
  dem.run(0);
  std::vector<Vec3> seen;
  ParticleSet ps = dem.gather_forces(seen);
  if (rank() != 0) return;
  ASSERT_EQ(ps.size(), 3u);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    std::size_t i = static_cast<std::size_t>(ids[k] - 1);  // gathered sorted by tag
    ASSERT_EQ(ps.id[i], ids[k]);
    for (int d = 0; d < 3; ++d) EXPECT_EQ(seen[i][d], f[k][d]) << "tag " << ids[k];  // no contacts: exactly ours
  }
}

TEST(Liggghts, ConstantForceMovesAParticleAsFOverM) {
  LiggghtsSession dem(MPI_COMM_WORLD, kScript, "capillary", "/dev/null", false);
  ParticleSet p0 = dem.gather();
  const Vec3 F{2e-7, -1e-7, 5e-8};
  dem.set_forces({1, 2, 3}, {F, {0, 0, 0}, {0, 0, 0}});
  const long steps = 200;
  dem.run(steps);
  ParticleSet p1 = dem.gather();
  if (rank() != 0) return;
  const double r = 1e-4, m = 2500.0 * 4.0 / 3.0 * M_PI * r * r * r, t = steps * dem.dt();
  // velocity Verlet integrates a constant force exactly: x = x0 + F t^2 / (2 m)
  for (int d = 0; d < 3; ++d) {
    double expected = 0.5 * F[d] / m * t * t;
    EXPECT_NEAR(p1.centre[0][d] - p0.centre[0][d], expected, 1e-9 * std::abs(expected)) << "axis " << d;
    EXPECT_EQ(p1.centre[1][d], p0.centre[1][d]);  // no force, no motion
  }
}

TEST(Liggghts, MissingFixIsAClearError) {
  try {
    LiggghtsSession dem(MPI_COMM_WORLD, kScript, "nosuchfix", "/dev/null", false);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the script defines no fix 'nosuchfix'"), std::string::npos) << e.what();
  }
}

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  if (rank() != 0) {  // one report
    auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
  }
  int rc = RUN_ALL_TESTS();
  MPI_Finalize();
  return rc;
}
