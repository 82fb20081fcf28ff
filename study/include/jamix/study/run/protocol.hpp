#pragma once
// Valve controllers: they react to the clock and the mean drop and act on the
// silo only through its valve API (close_orifice / open_orifice), seen here
// as `Valves` so that the same protocol drives the DEM silo and the
// kinematic reduced model.
//   open        nothing to do (T = 0 in the paper)
//   controlled  switch_orifices[0] closed first; each time the mean drop since
//               the last switch reaches T, the closed one opens and the other
//               closes; the run's natural end is switches x T of drop (paper:
//               14 periods, each orifice closed and opened 7 times)
//   random      nothing to do: the orifices jam and unjam by themselves
//   schedule    the listed actions at their time or drop

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/arches/jam_monitor.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

/// The valve API a controller may use.
class Valves {
 public:
  virtual ~Valves() = default;
  virtual void close_orifice(int k) = 0;  ///< k counted from 1
  virtual void open_orifice(int k) = 0;
};

/// The DEM silo's valves.
class SiloValves final : public Valves {
 public:
  explicit SiloValves(dem::Silo& silo) : silo_(silo) {}
  void close_orifice(int k) override { silo_.close_orifice(k); }
  void open_orifice(int k) override { silo_.open_orifice(k); }

 private:
  dem::Silo& silo_;
};

class Controller;

/// Why a run with stop_when_all_jammed should end now ("" when it should
/// not): every orifice is jammed, or every one is jammed or closed by a
/// valve (at least one jammed) and no valve will move unless grains flow.
/// Without the second case a controlled run whose open orifices jam waits
/// for a drop that never comes.
std::string nothing_can_flow(const arches::JamMonitor& monitor, int orifices, const Controller& controller, double t,
                             double drop);

class Controller {
 public:
  explicit Controller(const ProtocolDef& def);

  /// Valve actions at the start of the discharge (t = 0, drop = 0).
  void start(Valves& silo);
  /// Called at every sample; acts when the protocol says so.
  void update(Valves& silo, double t, double drop);
  /// The protocol's own end (controlled: all periods done); others never end by themselves.
  bool finished(double drop) const;
  /// Whether a valve may still move without more drop: a schedule entry
  /// given by time and not yet done, or a controlled switch already due at
  /// `drop` (switches happen at most one per sample). Otherwise, once
  /// nothing flows, no valve moves again.
  bool may_act_without_flow(double drop) const;
  /// Periods begun so far (controlled).
  int period() const { return period_; }

  nlohmann::json save() const;
  void restore(const nlohmann::json& j);

 private:
  void set_period(Valves& silo, int p);
  ProtocolDef def_;
  int period_ = 0;
  std::vector<bool> done_;  // schedule entries executed
};

}  // namespace jamix::study
