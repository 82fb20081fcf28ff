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
#include "jamix/study/fill.hpp"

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

struct MixingDef {
  bool enabled = true;                ///< write DIR/mixing.csv
  std::vector<double> heights{4.0};   ///< [d] box centres above the floor (paper: 4, 6, 8, 30, 110)
  double box_height = 4.0;            ///< [d] h
  double box_width = 18.0;            ///< [d] l
  double every = 0.5;                 ///< [tau] between rows of mixing.csv
};

struct JammingDef {
  bool enabled = true;                   ///< look for arches when an orifice stops
  double jam_time = 5.0;                 ///< [tau] quiet time before a blocked orifice counts as jammed
  double settled_kinetic_energy = 1e-3;  ///< [m g d] mean KE per grain near the orifice for a jam
  double check_every = 0.5;              ///< [tau] how often quiet orifices are checked for an arch
  bool stop_when_all_jammed = true;      ///< end the run (with a report) once every orifice is jammed
};

struct Scene {
  std::string source;  ///< file it came from, or "built-in:quickstart"
  std::string name;    ///< file stem
  std::uint64_t seed = 1;

  dem::SiloBuildDef silo{};   ///< [silo] geometry, fill_height; [particles] polydispersity
  dem::SiloRunDef run{};      ///< [silo] feed; [valve]
  dem::ContactParams contact{};
  std::optional<double> dt;   ///< [tau]; empty = "auto" (t_c/50 of the lightest pair)
  double skin = 0.1;          ///< [d] Verlet skin
  std::optional<double> duration;  ///< [tau] of discharge after the fill
  std::optional<double> drop;      ///< [d] of mean drop after the fill (alternative to duration)
  ProtocolDef protocol{};
  FillDef fill{};
  OutputDef output{};
  MixingDef mixing{};
  JammingDef jamming{};

  /// The time step this scene uses.
  double time_step() const;
  /// Everything resolved, as JSON (summary.json's "scene").
  nlohmann::json to_json() const;
  /// A hash of what determines the filled silo (geometry, grains, contact, dt, fill, seed):
  /// a saved fill with the same hash can be reused.
  std::string fill_hash() const;
  /// Cross-key checks (geometry, protocol against geometry); throws InputError.
  void validate() const;
};

/// `overrides` are "section.key=value" strings (TOML values: 4, 2e5, "none",
/// [4, 8]) applied on top of the file, as `jamix run --set` does; they are
/// checked like keys in the file.
Scene read_scene_file(const std::string& path, const std::vector<std::string>& overrides = {});
Scene parse_scene(const std::string& toml_text, const std::string& source,
                  const std::vector<std::string>& overrides = {});
/// The built-in default scene (README), also shipped as scenes/quickstart.toml.
Scene quickstart_scene();
/// The quickstart scene's TOML text (scenes/quickstart.toml, compiled in).
const char* quickstart_toml();

/// Levenshtein distance, for "did you mean" suggestions.
int edit_distance(const std::string& a, const std::string& b);

}  // namespace jamix::study
