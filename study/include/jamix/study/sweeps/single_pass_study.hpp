#pragma once
// The single-pass study (the paper's Figs. 2 to 4): one run per value of T
// (T = 0 is the open silo), optionally the random mechanism, each to the same
// mean drop; then M_s per variant and height from the tenth-degree fit, the
// table of M_s against T and height, and the plots.
//
// Long sweeps: each variant is an ordinary run in DIR/<variant>/ (with its own
// checkpoints); a variant with a summary.json is finished and is skipped, one
// with only a checkpoint is resumed. `shard = {i, n}` runs the variants whose
// index is i modulo n, so a cluster's job array can split the sweep; the
// report step (`report_only`) then gathers whatever is finished.

#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

struct SinglePassStudyDef {
  std::string base_scene;               ///< controlled-geometry scene (its protocol is replaced per variant)
  std::string random_scene;             ///< random-mechanism scene (D = 2 d); empty = none
  std::vector<std::string> set;         ///< scene-key overrides ("silo.fill_height=80") applied to both scenes
  std::vector<double> T{0.0, 38.4};     ///< [d] switching periods (0 = all open)
  double drop = 0.0;                    ///< [d] mean drop of every run; 0 = the base scene's drop, else max(T) x switches
  std::string out;                      ///< study folder
  int shard_index = 0, shard_count = 1; ///< run variants with index % count == index
  bool report_only = false;             ///< only write the report (finished variants, and unfinished ones marked)
  /// The file in each variant's folder the report reads M from: the run's own mixing.csv, or another reading of
  /// the same run (`jamix remeasure-mixing` writes mixing_contiguous.csv). The report's files then carry the
  /// reading's name (mixing_contiguous.csv: table_contiguous.md, steady_contiguous.csv, fig2c_..._contiguous.png).
  std::string mixing_file = "mixing.csv";
  RunConfig run{};                      ///< threads, fill cache, quiet (out and resume are set per variant)

  void validate() const;
};

/// What the report's files carry after their name for a reading: "" for mixing.csv, "_contiguous" for
/// mixing_contiguous.csv (validate() admits only mixing.csv and mixing_<reading>.csv).
std::string reading_suffix(const std::string& mixing_file);

/// Runs (or resumes) the variants of this shard, then writes the report:
/// DIR/steady.csv, DIR/table.md, DIR/fig*.png, from the finished variants and
/// from the unfinished ones' mixing.csv so far (marked, never as final).
/// Returns 0, or the status of the variant that stopped it (4: stopped by a
/// signal and checkpointed; call again to resume), without the report.
int single_pass_study(const SinglePassStudyDef& def, std::ostream& log);

}  // namespace jamix::study
