#pragma once
// The same scene for LAMMPS (the engine the paper used, MPI-parallel): a data
// file of the filled silo and an input deck with the same grains, walls,
// contact law, gravity, time step and skin, and back again: the deck dumps
// the grains below the floor, and import_lammps_efflux turns that dump into
// jamix's efflux.csv and flow rates, so the two engines are compared with
// the same code.
//
// Feed in LAMMPS: "none" lets leavers fall out of the box (lost atoms are
// ignored); "multipass" and "single-pass" make z periodic, so a leaver falls
// back in from the top of the box at the x and y where it left, keeping its
// velocity. That is exactly jamix's multipass with silo.reinsert = "fall"
// (the same period, dem::recirculation_period), the feed to compare the two
// engines on. jamix's default, reinsert = "surface" (the paper), puts the
// grain on the free surface at rest instead, which keeps the column taller
// (no grains in flight) and changes the flow of a short column measurably.
// Valves: a schedule with times becomes a sequence of runs between which
// the grains in each valve region move from the integrated group to the
// frozen one (and back). Drop-controlled protocols have no LAMMPS
// equivalent here and are refused.

#include <iosfwd>
#include <string>

#include "jamix/dem/silo.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

struct LammpsExportDef {
  double dump_every = 0.05;  ///< [tau] interval of the efflux dump (a leaver is in the dump zone for ~0.5 tau); 0 = no dump
  bool open_orifices = true; ///< remove the fill's plugs (false: the silo is exported as it is)
};

/// Writes DIR/silo.data, DIR/in.silo, DIR/colors.csv (id,color) and DIR/README.txt
/// (how to run it). `silo` is the filled silo with its plugs in; the export opens the orifices.
void export_lammps(const Scene& scene, dem::Silo silo, const std::string& dir, const LammpsExportDef& def = {});

/// Reads the efflux dump written by the deck (frames of the grains below the
/// floor); a grain that appears in a frame and was not in the previous one has
/// just left. Writes DIR/efflux.csv and DIR/summary.json (flow_rate,
/// flow_rate_err, flow_window, exits, the same rule as jamix runs). `colors`
/// is the colors.csv written by export_lammps (may be empty).
void import_lammps_efflux(const Scene& scene, const std::string& efflux_dump, const std::string& colors_csv,
                          const std::string& out_dir, std::ostream& log);

}  // namespace jamix::study
