#pragma once
// The kinematic reduced model (fidelity level "kinematic"): no contacts at all.
//
// Velocity field (Nedderman & Tuzun, Powder Technol. 22, 243 (1979)). With z
// up and v(x, z) >= 0 the downward speed, grains drift sideways towards faster
// downward flow, u = B dv/dx, and continuity du/dx - dv/dz = 0 then gives
//   dv/dz = B d2v/dx2,
// a diffusion equation in which height plays the role of time. An orifice at
// x_k that lets through an area flux q_k [d^2/tau] is a point sink whose
// solution is
//   v_k = q_k G(x - x_k, z + z0),   G(s, h) = exp(-s^2 / (4 B h)) / sqrt(4 pi B h),
//   u_k = B dv_k/dx = -q_k (x - x_k) / (2 (z + z0)) G.
// The shift z0 = D^2 / (24 B) gives the profile at the floor the variance
// D^2 / 12 of a uniform outflow over the orifice width (a shift in z keeps G
// a solution). The side walls are mirrors: images at -x_k and 2L - x_k (and
// their periodic repeats) make u = 0 on them. The field is the sum over the
// flowing orifices, and the integral of v over the width is sum q_k at every
// height, so the column loses exactly what the orifices let out.
//
// Grains are points at a fixed number density n [grains per d^2 of the x-z
// plane], moved by (u, -v) and a horizontal random walk with <dx^2> = 2 b_p
// |dz| (the diffusing-void picture: a grain moves sideways only when it
// moves down). That walk has a diffusivity D = b_p v that varies across the
// flow, and a walk with D(x) alone drifts towards low D (Ito): the density
// n(x, z) obeys dn/dt = -d(u n)/dx + d(v n)/dz + d2(D n)/dx2, and with
// du/dx = dv/dz a uniform n stays uniform only if the drift is u + dD/dx.
// Since dv/dx = u / B, that is u (1 + b_p / B): without it points crowd into
// the slow regions between the orifices and the orifices let out less than
// q_k (4 % less at b_p = 0.5 d, B = 2 d; 15 % at B = 0.7 d). A point below
// the floor leaves through the nearest flowing orifice. Orifice k flowing
// lets out W_k grains per tau, q_k = W_k / n.
//
// Jamming: each open orifice is a two-state chain (flowing, jammed) with
// the pooled rates of a markov_rates.json (`jamix jamstats`), conditioned on
// the number of adjacent orifices flowing. A jammed orifice has q_k = 0; the
// run's jam monitor then sees it fall quiet and logs the jam exactly as it
// does for the DEM (jam_monitor.hpp), so both write the same events.jsonl.
// The DEM's jams are those pauses that last the monitor's jam_time t_j, and
// their durations are counted from the last efflux: so r_j is a rate of
// such pauses per flowing time and 1 / r_u their mean length, t_j included.
// The chain reproduces both: a jam cannot end before t_j, and after it ends
// at r_u / (1 - r_u t_j) (at once if r_u t_j >= 1), which keeps the mean
// length 1 / r_u. (A plain two-state chain would have every jam shorter
// than t_j go unseen and give exp(-r_u t_j) of the jams: 0.37 of them at
// r_u = 0.2 / tau.) Valves (the controlled protocol) set q_k = 0 too.
//
// Outputs: those of `jamix run` (run.hpp) except snapshots and pictures:
// summary.json (with "model": "kinematic" and the parameters), efflux.csv,
// events.jsonl, mixing.csv, passes.csv, and checkpoint.jck (every
// output.checkpoint_every seconds; --resume continues a stopped run and
// repeats the uninterrupted one byte for byte).

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

/// The tabulated velocity field of a silo's orifices for one set of area fluxes.
class KinematicField {
 public:
  /// Unit-flux tables of every orifice on a grid of spacing `cell` over
  /// [0, L] x [0, height + 1]. Throws InputError for B <= 0, cell <= 0 or a bad geometry.
  KinematicField(const dem::SiloGeometry& geometry, double height, double diffusion_length, double cell);

  /// Area flux per orifice [d^2/tau] (0 for a closed or jammed one).
  void set_fluxes(const std::vector<double>& q);
  const std::vector<double>& fluxes() const { return q_; }

  /// {u, v} at (x, z): u horizontal [d/tau], v the downward speed [d/tau], from the table.
  std::pair<double, double> velocity(double x, double z) const;
  /// The same from the formula (the tests compare the two, and check continuity on it).
  std::pair<double, double> velocity_exact(double x, double z) const;

  double z0() const { return z0_; }

 private:
  std::pair<double, double> unit_velocity(int k, double x, double z) const;  // orifice k-1 at q = 1

  dem::SiloGeometry g_;
  double height_, B_, cell_, z0_;
  int nx_ = 0, nz_ = 0, images_ = 1;
  std::vector<double> q_;
  std::vector<std::vector<float>> unit_u_, unit_v_;  // per orifice, nx * nz
  std::vector<float> u_, v_;                         // the current sum
};

/// One grain's move that the model's transport constants are fitted to: from
/// (x0, z0) down to height z1, where it was at x1, dt later (a grain present
/// in a run's first and last snapshots, or a multipass pass from the free
/// surface to the floor).
struct TransportSample {
  double x0, z0;  ///< [d] start
  double x1, z1;  ///< [d] end, z1 < z0
  double dt;      ///< [tau] time taken
};

/// B and b_p fitted to a steady flow's grain moves.
///
/// B: least squares on ln(dt_model / dt) over the samples, where dt_model is
/// the time the model's mean path from (x0, z0) (drift u (1 + b_p / B))
/// takes to come down to z1 (fluxes q fixed: the flow rate is fitted
/// separately), by a scan of B on a log grid with a parabolic refinement of
/// the best point. b_p: the horizontal scatter about the mean path at
/// arrival, b_p = sum r^2 / (2 sum (z0 - z1)) with r = x1 - x_path(z1) (the
/// model's <dx^2> = 2 b_p |dz|); it includes whatever the mean path misses,
/// so it bounds the grains' own diffusion from above. The two are found
/// together, alternating three times from b_p = 0.
struct TransportFit {
  double diffusion_length = 0.0;       ///< [d] B at the least squares
  double grain_diffusion = 0.0;        ///< [d] b_p
  double rms_log_time = 0.0;           ///< [-] rms of ln(dt_model / dt) at the fit
  double rms_log_time_at_default = 0.0;///< [-] the same at KinematicDef's B = 2 d, b_p = 0.5 d
  std::size_t samples = 0;
  std::vector<std::pair<double, double>> scan;  ///< (B, rms of ln ratio) over the grid
};
/// Throws InputError for fewer than 20 samples or fluxes that are all zero.
TransportFit fit_transport(const dem::SiloGeometry& geometry, double height, const std::vector<double>& q,
                           const std::vector<TransportSample>& samples);

/// Runs the scene with the kinematic model into config.out. Returns 0.
/// Throws InputError for bad input (an unreadable markov_rates, flow_rate of
/// the wrong length).
int run_kinematic(const Scene& scene, const RunConfig& config, std::ostream& log);

}  // namespace jamix::study
