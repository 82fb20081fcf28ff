#pragma once
// The fidelity ladder: the models jamix can run a scene with, from the most
// faithful to the cheapest, what each costs and how far its answers are from
// the best level measured (`jamix fidelity`), and the choice of the cheapest
// level a scene's tolerances allow (fidelity = "auto", `jamix plan`).
//
// Levels, in ladder order; each DEM level adds its reduction to the one
// before it, so the cost falls monotonically down the ladder:
//   paper         quasi-3D DEM at the paper's stiffness, k_n = 2e6, gamma_n = 50 (e = 0.96)
//   soft_2e5      k_n = 2e5, gamma_n scaled by sqrt(k_n / 2e6) so e stays 0.96; the
//                 automatic step t_c / 50 grows by sqrt(10)
//   soft_2e4      k_n = 2e4, the same scaling
//   short_column  soft_2e4 with the column cut to LadderDef::short_column (the paper
//                 sees plug flow above ~30 d)
//   disks_2d      short_column with 2D disks (thickness 0)
//   kinematic     no contacts (kinematic.hpp), its flow rates, density and Markov
//                 rates fitted to the best DEM level that ran, the full column
//   map           the learned map (multipass only): the kernel learned from each
//                 reference run's passes 2..1+kMapLearnPasses, iterated from that
//                 run's own state after them (map_compare.hpp); it predicts M per
//                 cycle only and runs inside `jamix fidelity`, not as a scene
//
// Observables (the names used in fidelity.json, the table and [observe.tolerance]):
//   flow_rate  total area flux through the orifices, sum_k W_k / n [d^2/tau]
//              (n = grains per d^2 of the x-z plane, so 2D and quasi-3D compare);
//              error relative: (level - reference) / reference
//   M_mean     mean of M(drop) at the lowest box height over [0, drop of the scene]; error absolute
//   M_end      mean of M over the last fifth of that window; error absolute
//   M_s        the steady value of M by the paper's rule (steady_state.hpp: degree-10 fit,
//              a window of a quarter of the run with a spread below 1 %); absent for a run
//              the rule finds no steady state in; error absolute
//   jam_rate   jams per orifice per tau; error absolute [1/tau]
//   avalanche  grains out per jam (exits / jams); error relative
//   M_cycle    multipass M after each grain's N-th pass (mixing_per_cycle), N the
//              last cycle every reference run resolves (window_cycles in the table);
//              error absolute
// Each error comes with its standard uncertainty from the spread over seeds,
// sqrt(se_level^2 + se_reference^2).

#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/study/run/fidelity_levels.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "jamix/study/run/size_estimate.hpp"

namespace jamix::study {

/// Passes per grain the map level learns from (each grain's passes 2..1+K).
inline constexpr int kMapLearnPasses = 2;

struct LadderDef {
  double short_column = 30.0;  ///< [d] the short_column level's fill height (paper: plug flow above ~30 d)
};

/// Why `level` cannot run `scene` ("" when it can): a mixing box above the
/// short column, the map outside multipass, an unknown name.
std::string level_not_applicable(const Scene& scene, const std::string& level, const LadderDef& ladder = {});
/// The scene at `level` (name and seed kept, fidelity set to the level).
/// Throws InputError with level_not_applicable's reason.
Scene scene_at_level(const Scene& scene, const std::string& level, const LadderDef& ladder = {});

/// `jamix fidelity SCENE.toml`.
struct FidelityDef {
  std::string scene;                 ///< path of the scene
  std::string out;                   ///< folder: DIR/<level>/seed<k>/ runs, DIR/fidelity.{json,md,png}
  std::vector<std::uint64_t> seeds{1, 2, 3};
  std::vector<std::string> levels;   ///< empty = every level
  double budget_s = 3600.0;          ///< [s] a level whose estimated CPU time per run exceeds this is skipped
  double speed = kPlanningSpeed;     ///< [grain-steps/s] for the estimate when no run of the level has finished
  LadderDef ladder{};
  int shard_index = 0, shard_count = 1;  ///< DEM runs with index % count == index
  bool report_only = false;
  /// The kinematic level's B and b_p: "literature" (KinematicDef's) or
  /// "fitted" (fit_transport on the reference's grain moves, where its flow
  /// was steady). The fit is recorded in the table either way.
  std::string kinematic_transport = "literature";
  RunConfig run{};                   ///< threads, fill cache, quiet

  void validate() const;
};

/// Runs what is missing (this shard's DEM runs; the kinematic level once the
/// reference has finished), then writes DIR/fidelity.json, fidelity.md and
/// fidelity.png from everything finished. Returns 0.
int fidelity_study(const FidelityDef& def, std::ostream& log);

/// The observables of one finished run folder (summary.json, mixing.csv,
/// passes.csv); a value it cannot give (no jams, a run that stopped short)
/// is absent. `window` [d] is the drop range M_mean and M_end are taken
/// over; `cycles` > 0 (multipass) the cycle M_cycle is taken at.
nlohmann::json measure_run(const std::string& dir, double window, int cycles = 0);

/// What fidelity = "auto" chose and why.
struct FidelityChoice {
  std::string level;
  std::string why;
};

/// The cheapest measured level of `table` (a fidelity.json) that can run the
/// scene and whose errors on the scene's requested observables with a
/// tolerance satisfy |error| + 2 uncertainty <= tolerance; the reference
/// level when none is cheaper or no tolerance is given. Throws InputError for
/// a table without levels.
FidelityChoice choose_fidelity(const Scene& scene, const nlohmann::json& table, const LadderDef& ladder = {});

/// The scene that will actually run: fidelity "scene" as it is; a level name
/// via scene_at_level; "auto" via choose_fidelity on scene.fidelity_table
/// (printing the choice to `log`). Throws InputError for auto without a table.
Scene resolve_fidelity(const Scene& scene, std::ostream& log);

/// `jamix plan`: what a run of the scene would compute, at which level and
/// why, without running it.
int plan_command(const Scene& scene, std::ostream& out);

/// Runs a resolved scene with the model its fidelity names (DEM or kinematic).
int run_resolved(const Scene& scene, const RunConfig& config, std::ostream& log);

}  // namespace jamix::study
