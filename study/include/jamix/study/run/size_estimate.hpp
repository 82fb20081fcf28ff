#pragma once
// How large and how long a DEM run of a scene is, known before anything is
// built: the grain count and the memory the run will hold, against what this
// machine has, and the planned discharge with its CPU time. `jamix run`
// prints both and refuses a scene that cannot fit before the fill (one of a
// billion orifices allocated for 40 s and died of bad_alloc) or would take
// more than a year; `jamix plan` prints the same lines.

#include <cstddef>
#include <iosfwd>
#include <string>

#include "jamix/study/run/scene.hpp"

namespace jamix::study {

/// Bytes a grain costs a run at its peak. The engine's own figure is measured
/// by bench_silo after stepping (docs/performance.md: 457 bytes per particle
/// on 1 thread, 481 - 488 on 2, for state, bookkeeping, the neighbour list
/// with its history and the rebuild's buffers); 500 covers it. A checkpoint
/// then serializes the world into one buffer (about 300 bytes per grain: the
/// 165 of its per-grain arrays and ~135 of the neighbour list at ~3.5 entries
/// per grain), which may hold twice that while it grows: 600 more.
inline constexpr double kEngineBytesPerGrain = 500.0;
inline constexpr double kCheckpointBytesPerGrain = 600.0;
inline constexpr double kBytesPerGrain = kEngineBytesPerGrain + kCheckpointBytesPerGrain;

struct SizeEstimate {
  double mobile_grains = 0.0;  ///< as the silo builder makes them
  double wall_grains = 0.0;    ///< walls, floor and plugs, within a few per orifice
  double grains() const { return mobile_grains + wall_grains; }
  double bytes() const { return grains() * kBytesPerGrain; }
};

/// The DEM size of `scene` (a double count: any scene, however large, is counted without building it).
SizeEstimate estimate_size(const Scene& scene);

/// This machine's memory in bytes: what a new process can take now
/// (MemAvailable in /proc/meminfo; free pages where that is missing) and in all.
struct MachineMemory {
  double available = 0.0;
  double total = 0.0;
};
MachineMemory machine_memory();

/// "about 2,100 grains (2,000 mobile, 100 wall), about 2.3 MiB of memory; this machine has 21.9 GiB available of 23.5 GiB"
std::string describe_size(const SizeEstimate& size, const MachineMemory& memory);
/// Whether the estimate fits in what the machine has available.
bool fits_in_memory(const SizeEstimate& size, const MachineMemory& memory);
/// Throws InputError saying how much the scene needs, how much the machine
/// has, and which keys make it smaller, unless it fits.
void require_fits_in_memory(const SizeEstimate& size, const MachineMemory& memory, const Scene& scene);

/// Cores this process may run on (its CPU affinity; the hardware's count where that is unknown).
int machine_cores();
/// Warns on `log` when `threads` exceeds machine_cores(): threads beyond the
/// cores wait for each other (256 on 2 cores ran 30 times slower than 2).
void warn_if_more_threads_than_cores(int threads, std::ostream& log);

/// Grains per d^2 of the x-z plane a scene's packing holds, and the area flux
/// of one orifice [d^2/tau] by the Beverloo fit of docs/validation.md: what
/// the estimates below assume, and what the kinematic model
/// (models/kinematic.hpp) uses when the scene gives none (KinematicDef).
double default_grains_per_area(const Scene& scene);
double beverloo_area_flux(double orifice_width);

/// [grain-steps/s per core] What the estimates below assume one core steps: the production rate of
/// docs/performance.md ("What a variant costs": 1.0e7 before issue 21's last levers, 1.46e7 after them on the
/// 160 d study runs, two runs side by side), rounded down. Runs beside a build or a third process go slower.
inline constexpr double kPlanningSpeed = 1.0e7;

/// Estimated CPU seconds of one DEM run of the scene: grains from the
/// packing estimate, steps from the duration or the drop at the Beverloo
/// flow rate, at `speed` grain-steps per second.
double estimated_cpu_seconds(const Scene& scene, double speed = kPlanningSpeed);
/// [tau] The discharge a scene plans: its duration, or its drop (given, or
/// protocol.switches x protocol.T) at the Beverloo flow rate.
double estimated_discharge_time(const Scene& scene);
/// "planned discharge: a mean drop of 1e+12 d (integration.drop), about 2.1e+12 tau; about 1e+05 years of CPU
/// at 1e7 grain-steps/s (the fill comes on top)": what jamix run prints before its fill, and jamix plan.
std::string describe_planned_discharge(const Scene& scene);
/// [CPU s] A DEM discharge estimated to take longer than this (a year) is
/// refused by jamix run unless --allow-long is given: `drop = 1e12` used to
/// run until it was killed.
inline constexpr double kLongestPlannedCpuSeconds = 365.25 * 86400.0;

}  // namespace jamix::study
