#pragma once
// Scenes: what to simulate and what to observe, read from TOML. Every key has
// a default; an unknown key is an error that names it and suggests the
// nearest valid one; a wrong type or value names the key, the value and what
// is allowed. Keys and sections are listed in docs/scenes.md.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/dem/contact_law.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/dem/silo_builder.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/study/run/fill.hpp"

namespace jamix::study {

enum class ProtocolKind { Open, Controlled, Random, Schedule };
const char* protocol_name(ProtocolKind k);

/// One scheduled valve action: at a time or at a mean drop.
struct ScheduleEntry {
  std::optional<double> time;  ///< [tau] after the start of the discharge
  std::optional<double> drop;  ///< [d] mean drop since the start of the discharge
  int orifice = 1;             ///< counted from 1
  bool open = false;           ///< true: open, false: close
};

struct ProtocolDef {
  ProtocolKind kind = ProtocolKind::Open;
  double T = 0.0;                         ///< [d] controlled: mean drop between switches (paper: 0 to 38.4)
  std::vector<int> switch_orifices{2, 4}; ///< controlled: the orifices closed alternately
  int switches = 14;                      ///< controlled: switchings before the run ends (paper: 14)
  std::vector<ScheduleEntry> schedule;    ///< schedule: the actions, in any order
};

struct OutputDef {
  double snapshot_every = 0.0;    ///< [tau] LAMMPS-style dumps in DIR/snapshots; 0 = first and last only
  double picture_every = 0.0;     ///< [tau] PNG pictures in DIR/pictures; 0 = first and last only
  double checkpoint_every = 60.0; ///< [s] wall-clock time between checkpoints
  double sample_every = 0.02;     ///< [tau] mean-drop, mixing and progress sampling interval
  int picture_width = 900;        ///< [px]
};

struct MixingDef {  // where the boxes are; whether mixing is measured at all is observe.mixing
  std::vector<double> heights{4.0};   ///< [d] box centres above the floor (paper: 4, 6, 8, 30, 110)
  double box_height = 4.0;            ///< [d] h
  double box_width = 18.0;            ///< [d] l
  double every = 0.5;                 ///< [tau] between rows of mixing.csv
};

struct JammingDef {  // how jams are detected; whether they are looked for at all is observe.events
  double jam_time = 5.0;                 ///< [tau] quiet time before a blocked orifice counts as jammed
  double settled_kinetic_energy = 1e-3;  ///< [m g d] mean KE per grain near the orifice for a jam
  double check_every = 0.5;              ///< [tau] how often quiet orifices are checked for an arch
  bool stop_when_all_jammed = true;      ///< end the run (with a report) once every orifice is jammed
  /// [tau] jam statistics (`jamix jamstats`, `jamix sweep`) begin this long
  /// after the discharge starts, so the first avalanches through the fill's
  /// plugs and the arches the fill left are not counted as the regime's.
  double warmup = 0.0;
};

/// What a scene observes: jamix computes only these (`[observe]`). Efflux
/// rows (efflux.csv) and the flow rate per orifice are always written: they
/// are what every other observable counts and cost nothing.
struct ObserveDef {
  bool flow = true;       ///< flow rate per orifice is a question the scene asks (fidelity = "auto" weighs its error)
  bool events = true;     ///< jam / unjam events: arch graphs over quiet orifices (valve events are always logged)
  bool mixing = true;     ///< colour boxes and DIR/mixing.csv ([mixing] says where)
  bool passes = true;     ///< multipass pass records, DIR/passes.csv (never outside multipass)
  bool snapshots = true;  ///< LAMMPS-style dumps and PNG pictures (else none, not even first and last)
  /// Observable name (fidelity.hpp: flow_rate, M_mean, M_end, jam_rate, avalanche, M_cycle) -> the
  /// largest error tolerated, in that observable's unit ([observe.tolerance]); used by fidelity = "auto".
  std::vector<std::pair<std::string, double>> tolerance;
};

/// The kinematic reduced model (fidelity level "kinematic", kinematic.hpp):
/// no contacts; grains are points advected by the kinematic velocity field of
/// the open, flowing orifices, with a random walk, and each orifice jams and
/// unjams as a Markov chain.
struct KinematicDef {
  double diffusion_length = 2.0;  ///< [d] B in dv/dz = B d2v/dx2 (Nedderman & Tuzun 1979 found 2-3 d)
  double grain_diffusion = 0.5;   ///< [d] b_p: a grain's horizontal random walk, <dx^2> = 2 b_p |dz|
  std::vector<double> flow_rate;  ///< [grains/tau] per orifice while flowing; empty = the Beverloo fit of docs/validation.md
  double grains_per_area = 0.0;   ///< [1/d^2] grains per unit x-z area of the column; 0 = from a packing fraction of 0.6 (0.82 in 2D)
  std::string markov_rates;       ///< markov_rates.json (jamix jamstats) giving jam/unjam rates; empty = orifices never jam
  double dt = 0.02;               ///< [tau] time step
  double cell = 0.25;             ///< [d] grid spacing of the tabulated velocity field
};

struct Scene {
  std::string source;  ///< file it came from, or "built-in:quickstart"
  std::string name;    ///< file stem
  std::uint64_t seed = 1;

  dem::SiloBuildDef silo{};   ///< [silo] geometry, fill_height; [particles] polydispersity
  dem::SiloRunDef run{};      ///< [silo] feed; [valve]
  dem::ContactParams contact{};
  std::optional<double> dt;   ///< [tau]; empty = "auto" (t_c / steps_per_collision of the lightest pair)
  double steps_per_collision = dem::kDefaultStepsPerCollision;  ///< [-] the "auto" step's fraction of t_c
  double skin = 0.1;          ///< [d] Verlet skin
  std::optional<double> duration;  ///< [tau] of discharge after the fill
  std::optional<double> drop;      ///< [d] of mean drop after the fill (alternative to duration)
  ProtocolDef protocol{};
  FillDef fill{};
  OutputDef output{};
  MixingDef mixing{};
  JammingDef jamming{};
  ObserveDef observe{};
  KinematicDef kinematic{};
  /// "scene" = run exactly what the scene says; a level name (fidelity.hpp) = run the scene at that
  /// level of the fidelity ladder; "auto" = the cheapest level within observe.tolerance, from fidelity_table.
  std::string fidelity = "scene";
  std::string fidelity_table;  ///< a fidelity.json written by `jamix fidelity`, for fidelity = "auto" (relative to the scene file)

  /// The time step this scene uses.
  double time_step() const;
  /// Everything resolved, as JSON (summary.json's "scene").
  nlohmann::json to_json() const;
  /// A hash of what determines the filled silo (geometry, grains, contact, dt, fill, seed):
  /// a saved fill with the same hash can be reused.
  std::string fill_hash() const;
  /// Cross-key checks (geometry, protocol against geometry); throws InputError.
  void validate() const;
  /// The checks of the silo alone (geometry, grains, its size): what an
  /// analysis of a dump reads. validate() makes them first.
  void validate_silo() const;
};

/// What a scene is read for. A run needs every key consistent (a length of
/// run, mixing boxes that fit); an analysis of a dump (jamix arches) reads
/// only the silo's geometry, so a scene that gives the geometry must do.
enum class SceneUse { Run, Silo };

/// `overrides` are "section.key=value" strings (TOML values: 4, 2e5, "none",
/// [4, 8]) applied on top of the file, as `jamix run --set` does; they are
/// checked like keys in the file.
Scene read_scene_file(const std::string& path, const std::vector<std::string>& overrides = {},
                      SceneUse use = SceneUse::Run);
Scene parse_scene(const std::string& toml_text, const std::string& source,
                  const std::vector<std::string>& overrides = {}, SceneUse use = SceneUse::Run);
/// The built-in default scene (README), also shipped as scenes/quickstart.toml.
Scene quickstart_scene();
/// The quickstart scene's TOML text (scenes/quickstart.toml, compiled in).
const char* quickstart_toml();

/// Levenshtein distance, for "did you mean" suggestions.
int edit_distance(const std::string& a, const std::string& b);

}  // namespace jamix::study
