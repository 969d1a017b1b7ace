#pragma once
// Evaporative cooling (docs/theory.md §5.4): the quasi-steady vapour and heat balances,
// coupled through each meniscus' p_v*(T) and its latent heat, solved together by Newton's
// method on one sparse system.
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/SparseCore>
#include <Eigen/UmfPackSupport>

#include "poredry/drying.hpp"
#include "vapour_solver.hpp"

namespace poredry::drying {

// Heat links on the vapour graph's links: conductance h_e = lambda_e * geometry_e (W/K),
// geometry_e = g_e / c (the vapour link's A/L; inside the aggregate divided by the
// porosity, so that the whole cross-section conducts), lambda_e from the phases of the two
// pores for a pore-pore link (pore_link[e]) and the air's for every link of the layer.
struct HeatGraph {
  std::vector<double> geometry;        // per directed edge of the vapour graph, m
  std::vector<std::uint8_t> pore_link;  // 1: both ends pores (lambda from their phases)
  std::vector<double> bulk_geometry;    // per node, to the air above the layer, m
  // [vapour] meniscus = "throat": a wet node's menisci sit in its throats and open faces, so
  // the heat of a link between a gas and a wet node reaches them across the gas side alone,
  // as the vapour leaves them (the vapour graph's g_gas_wet, g_wet_gas, bulk_wet over c).
  // Per directed edge (i gas, j wet: gas_wet; i wet, j gas: wet_gas), and per wet node to
  // the air; empty with the menisci at the pore centres.
  std::vector<double> gas_wet_geometry, wet_gas_geometry, bulk_wet_geometry;
  double link(std::int64_t e, bool i_gas, bool j_gas) const {
    if (gas_wet_geometry.empty() || i_gas == j_gas) return geometry[e];
    return i_gas ? gas_wet_geometry[e] : wet_gas_geometry[e];
  }
  double bulk(std::int64_t i, bool gas) const {
    return bulk_wet_geometry.empty() || gas ? bulk_geometry[i] : bulk_wet_geometry[i];
  }
  // per pore on the bottom face: its share of the face over its centre's height above it
  // (the link to a support, m) and its share of the face (a flux's, m^2); 0 elsewhere
  std::vector<double> bottom_geometry, bottom_area;
};

// The properties and boundary conditions of the heat balance, all from DryingOptions
// (heat_parameters): no value of their own, so that the config schema stays the one place
// of every default.
struct HeatParameters {
  static constexpr double kUnset = __builtin_nan("");
  double air_temperature_K = kUnset;
  double latent_heat_J_kg = kUnset;
  double air_W_m_K = kUnset;     // the boundary layer and the links of the layer
  double gas_W_m_K = kUnset;     // the gas in emptied pores
  double liquid_W_m_K = kUnset;
  double solid_W_m_K = kUnset;
  double porosity = kUnset;      // of the sample: the geometric mean's weight
  HeatBottom bottom = HeatBottom::adiabatic;
  double bottom_K = kUnset, bottom_W_m2 = kUnset;
  double vapour_factor = kUnset;  // c = delta P M / (R T_air), kg/(m s) per unit of u
  double bulk_u = kUnset;         // u of the bulk air
  // u* at a meniscus of temperature T (K) over liquid of pressure p_l (Pa, < 0 under suction;
  // 0 for a flat meniscus and always without Kelvin): p_v*(T) exp(p_l M / (rho_l R T))
  std::function<double(double T, double p_liquid)> wet_u;
  double boiling_K = kUnset;            // where p_v*(T) = P: no meniscus reaches it
};
// The run's heat parameters: porosity of the sample, c the vapour conductance factor, bulk_u
// the bulk air's u.
HeatParameters heat_parameters(const DryingOptions& opt, double porosity, double c, double bulk_u);

// lambda of a pore-pore link: the packed bed saturated with the link's fluid by the
// geometric mean lambda_s^(1 - eps) lambda_f^eps (Woodside & Messmer 1961); a link
// between a wet and an emptied pore is half of each in series.
double link_conductivity(const HeatParameters& hp, bool wet_a, bool wet_b);

// 64-bit indices (UMFPACK's dl routines): late in a drying of 20,000 particles the LU of
// 240,000 unknowns outgrew the int routines' workspace ("out of memory" with 20 GiB free)
using HeatMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, SuiteSparse_long>;

struct HeatSolution {
  int newton_iterations = 0;
  int factorisations = 0;
  double heat_in_W = 0;       // from the air (through the layer and its top) and the bottom
  double latent_out_W = 0;    // Delta h_v times the menisci's evaporation
};

// Solves both balances for every node's u and T (both hold the start on entry: the previous
// step's field), every wet node's u then u*(T) (Kelvin: u*(T, p_l) with liquid_pressure, per
// node, Pa; null: flat menisci). Newton to a relative update of 1e-12 in T
// and in u - u_bulk (residuals then at round-off), one sparse LU (UMFPACK) per jump and
// chord steps with it; throws poredry::Error if 60 Newton steps do not converge.
class CoupledHeatSolver {
 public:
  HeatSolution solve(const VapourGraph& graph, const HeatGraph& heat, const HeatParameters& hp,
                     const std::vector<std::uint8_t>& gas, std::vector<double>& u, std::vector<double>& T,
                     const std::vector<double>* liquid_pressure = nullptr);

 private:
  HeatMatrix J_;
  Eigen::UmfPackLU<HeatMatrix> lu_;
};

}  // namespace poredry::drying
