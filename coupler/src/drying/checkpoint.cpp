// A drying's state for a checkpoint, and a run continued from one (docs/theory.md §4.2: the
// clusters, thresholds and the solver's factor are rebuilt from the liquid and the gas flags).
#include <cmath>

#include <fmt/format.h>

#include "poredry/drying.hpp"
#include "poredry/error.hpp"
#include "drying_impl.hpp"

namespace poredry {

DryingState Drying::state() const {
  const Impl& m = *impl_;
  const drying::VapourField& f = m.field;
  DryingState st{drying_time_, m.ledger.evaporated.sum, m.ledger.evaporated.compensation,
                 m.ledger.liquid_total.value(), f.jumps_since_solve(), liquid_volume(), f.u, f.gas, f.changed(),
                 opt_.mode == SolverMode::compensated ? m.ledger.clock : -1.0, f.held_flux(), f.far_field_share(),
                 f.last_rate(), f.far_field_measures()};
  if (opt_.heat) {  // the held temperatures, and the rate they were solved at
    st.T = f.T;
    st.heat_rate_kg_s = f.heat_rate();
  }
  return st;
}

namespace {
// The pores and nodes of a checkpoint against the network: a damaged or edited checkpoint
// must fail here, not index outside the network later. Returns the pores' liquid sum.
NeumaierSum check_pores(const DryingState& st, const Network& net, std::size_t nodes) {
  const std::size_t np = net.n_pores();
  if (st.liquid_volume.size() != np || st.u.size() != nodes || st.gas.size() != nodes)
    throw Error(fmt::format("checkpoint: {} pores and {} vapour nodes, but this network and config have {} and {}",
                            st.liquid_volume.size(), st.u.size(), np, nodes));
  NeumaierSum total;
  for (std::size_t p = 0; p < np; ++p) {
    if (!(st.liquid_volume[p] >= 0 && st.liquid_volume[p] <= net.pore_volume[p]))
      throw Error(fmt::format("checkpoint: pore {} holds {} m^3 of liquid, its volume is {} m^3 (another network?)", p,
                              st.liquid_volume[p], net.pore_volume[p]));
    total.add(st.liquid_volume[p]);
    if (st.gas[p] > 1 || (st.gas[p] == 1 && st.liquid_volume[p] > 0))
      throw Error(fmt::format("checkpoint: pore {} is marked gas but holds {} m^3 of liquid", p, st.liquid_volume[p]));
  }
  for (std::size_t i = np; i < st.gas.size(); ++i)
    if (st.gas[i] != 1) throw Error(fmt::format("checkpoint: boundary-layer node {} is not marked gas", i));
  for (std::size_t i = 0; i < st.u.size(); ++i)
    if (!std::isfinite(st.u[i])) throw Error(fmt::format("checkpoint: vapour.u[{}] = {} is not finite", i, st.u[i]));
  for (auto k : st.changed)
    if (k < 0 || static_cast<std::size_t>(k) >= st.u.size())
      throw Error(fmt::format("checkpoint: local.changed names node {}, the vapour graph has {}", k, st.u.size()));
  // the pores are the state and the total follows from them. The tolerance lets through what
  // older checkpoints hold, written from an uncompensated running total, and still stops a
  // total of another state
  if (!(std::abs(st.liquid_total_m3 - total.value()) <= 1e-6 * net.void_volume))
    throw Error(fmt::format("checkpoint: liquid_total_m3 = {} but the pores hold {} m^3", st.liquid_total_m3,
                            total.value()));
  return total;
}

// The clock, the evaporated mass and the compensated mode's far field.
void check_clock(const DryingState& st, double initial_mass) {
  if (!(st.time_s >= 0 && std::isfinite(st.time_s) && st.evaporated_kg >= 0 && std::isfinite(st.evaporated_kg) &&
        std::isfinite(st.evaporated_compensation_kg)))
    throw Error(fmt::format("checkpoint: time {} s, evaporated {} kg: must be finite and >= 0", st.time_s,
                            st.evaporated_kg));
  // the evaporated mass cannot exceed what the sample held (twice it: a coupled run may take
  // liquid in through its top), and a compensated sum's low-order part never exceeds the sum
  // (an edited 1e308 overflowed the mass balance to NaN)
  if (!(st.evaporated_kg <= 2 * initial_mass && std::abs(st.evaporated_compensation_kg) <= st.evaporated_kg))
    throw Error(fmt::format("checkpoint: evaporated {} kg (compensation {} kg) of a sample that held {} kg: the "
                            "evaporated mass must be at most twice that and its compensation at most the mass itself",
                            st.evaporated_kg, st.evaporated_compensation_kg, initial_mass));
  if (!(std::isfinite(st.clock_s) && std::isfinite(st.held_flux_kg_s) && st.far_field_share >= 0 &&
        st.far_field_share <= 1 && st.last_rate_kg_s >= 0 && std::isfinite(st.last_rate_kg_s) &&
        st.far_field_measures >= 0))
    throw Error(fmt::format("checkpoint: clock {} s, held flux {} kg/s, far-field share {} ({} measures), last rate {} "
                            "kg/s: must be finite, the share in [0, 1], the measures and the rate >= 0",
                            st.clock_s, st.held_flux_kg_s, st.far_field_share, st.far_field_measures,
                            st.last_rate_kg_s));
}

// Heat: a temperature per vapour node, finite and above 0 K (where the field was at boiling
// the run had stopped), and a finite rate the held temperatures were solved at (< 0: not yet
// measured).
void check_heat(const DryingState& st, bool heat, std::size_t nodes) {
  if (!heat) {
    if (!st.T.empty()) throw Error("checkpoint: it holds temperatures (heat.T), but this run has [physics] heat off");
    return;
  }
  if (st.T.size() != nodes)
    throw Error(fmt::format("checkpoint: {} temperatures (heat.T) for {} vapour nodes: a heat run's checkpoint holds "
                            "one per node (one written without heat cannot continue with it)",
                            st.T.size(), nodes));
  for (std::size_t i = 0; i < nodes; ++i)
    if (!(st.T[i] > 0 && std::isfinite(st.T[i])))
      throw Error(fmt::format("checkpoint: heat.T[{}] = {} K: must be finite and > 0", i, st.T[i]));
  if (!std::isfinite(st.heat_rate_kg_s))
    throw Error(fmt::format("checkpoint: heat_rate_kg_s = {}: must be finite", st.heat_rate_kg_s));
}
}  // namespace

void Drying::restore(const DryingState& st) {
  Impl& m = *impl_;
  const NeumaierSum total = check_pores(st, net_, m.field.u.size());
  check_clock(st, initial_mass_);
  check_heat(st, opt_.heat, m.field.u.size());
  m.ledger.liquid = st.liquid_volume;
  m.field.u = st.u;
  m.field.gas = st.gas;
  drying_time_ = st.time_s;
  m.ledger.clock = st.clock_s >= 0 ? st.clock_s : st.time_s;
  m.field.restore(st.jumps_since_solve, st.changed, st.held_flux_kg_s, st.far_field_share, st.far_field_measures,
                  st.last_rate_kg_s, opt_.heat ? st.heat_rate_kg_s : -1.0);
  if (opt_.heat) m.field.T = st.T;
  m.ledger.evaporated = {st.evaporated_kg, st.evaporated_compensation_kg};
  m.ledger.liquid_total = total;
  stop_reason_.clear();
  m.field.seal_gas_pockets();
  m.rebuild_clusters();
  make_solver();  // a fresh factorisation of the gas region as it is now: the same field to round-off
}

}  // namespace poredry
