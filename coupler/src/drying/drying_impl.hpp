#pragma once
// The parts of a drying, each owning its state; the facade (poredry::Drying) chooses them once
// in its constructor and runs them in order at each Haines jump.
#include <memory>
#include <vector>

#include "poredry/drying.hpp"
#include "clusters.hpp"
#include "drain_marks.hpp"
#include "drainage.hpp"
#include "interface.hpp"
#include "vapour_field.hpp"
#include "viscous.hpp"

namespace poredry {

struct Drying::Impl final : drying::ClusterEvents, drying::VapourField::KelvinValues {
  Impl(const Network& net, DryingOptions& opt);

  // ClusterEvents: lazy draining restarts the drains of clusters that changed; a split
  // carries the interface pores' rates along
  void cluster_changed(std::int64_t c) override { drainage->changed(c, clusters.ids()); }
  void cluster_split(std::int64_t c, std::int64_t nc, const std::vector<std::int64_t>& members) override {
    interface.split(c, nc, members, clusters.ids());
  }
  // KelvinValues: every interface pore at the vapour pressure of its own meniscus (with heat
  // at its own temperature), and the liquid pressure behind each for the coupled solve
  void set(std::vector<double>& u) override;
  const std::vector<double>& liquid_pressures() override;

  // A cluster's liquid is at -P_c where its entry meniscus is; with gravity it is
  // hydrostatic: p_l(z) = -T* + rho g (z_top - z), T* the entry threshold (which includes
  // the head at the entry throat). Without a meniscus there is no suction.
  double liquid_pressure(double pc, double z) const { return pc == 0.0 ? 0.0 : -pc + rho_g * (links.z_top - z); }
  double wet_u(double p_liquid) const;
  // clusters, thresholds and the interface from the liquid volumes and the gas flags alone
  void rebuild_clusters();
  // pore p has emptied: it turns to gas, its cluster splits where p held it together, and
  // its wet neighbours gain a meniscus in the throat to p
  void empty_pore(std::int64_t p);
  // the wet pores likeliest to empty next, at most `count` (exact mode's lookahead)
  std::vector<std::int64_t> forecast_emptying(int count) const;

  const Network& net;
  DryingOptions& opt;
  double rho_g = 0;  // gravity: rho_l g (0 when off)
  drying::LiquidLinks links;
  drying::VapourField field;
  drying::Ledger ledger;
  drying::DrainMarks marks;
  drying::Interface interface;
  drying::Clusters clusters;
  std::unique_ptr<drying::ViscousFlow> viscous;
  std::unique_ptr<drying::Drainage> drainage;
  std::vector<double> kelvin_pc;  // Kelvin: capillary pressure per cluster id (scratch)
  std::vector<double> kelvin_pl;  // Kelvin with heat: liquid pressure per vapour node (scratch)
};

}  // namespace poredry
