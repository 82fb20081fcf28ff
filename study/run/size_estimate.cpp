#include "jamix/study/run/size_estimate.hpp"

#include <fmt/format.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <ostream>
#include <sstream>
#include <thread>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/neighbor_list.hpp"
#include "jamix/dem/silo_builder.hpp"

namespace jamix::study {

namespace {

// 1234567 -> "1,234,567"; counts past 10^15 in scientific notation.
std::string grouped(double n) {
  if (!(n < 1e15)) return fmt::format("{:.3g}", n);
  std::string digits = fmt::format("{:.0f}", n), out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string human_bytes(double b) {
  const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  int u = 0;
  while (b >= 1024.0 && u < 6) b /= 1024.0, ++u;
  return u == 0 ? fmt::format("{:.0f} bytes", b) : fmt::format("{:.3g} {}", b, units[u]);
}

// A "Key:   123 kB" line of /proc/meminfo, in bytes; -1 when absent.
double meminfo_bytes(const std::string& key) {
  std::ifstream in("/proc/meminfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key + ":", 0) != 0) continue;
    std::istringstream fields(line.substr(key.size() + 1));
    double kib = -1.0;
    fields >> kib;
    return kib >= 0.0 ? kib * 1024.0 : -1.0;
  }
  return -1.0;
}

}  // namespace

SizeEstimate estimate_size(const Scene& scene) {
  SizeEstimate e;
  e.mobile_grains = dem::mobile_grain_count(scene.silo);
  // The wall count needs a geometry a World can hold (past it, lattice sizes overflow); the mobile grains tell.
  if (e.mobile_grains <= static_cast<double>(dem::NeighborList::kMaxGrains))
    e.wall_grains = dem::wall_grain_estimate(scene.silo);
  return e;
}

MachineMemory machine_memory() {
  MachineMemory m;
  m.total = meminfo_bytes("MemTotal");
  m.available = meminfo_bytes("MemAvailable");
  const double page = static_cast<double>(::sysconf(_SC_PAGESIZE));
  if (m.total < 0.0) m.total = page * static_cast<double>(::sysconf(_SC_PHYS_PAGES));
  if (m.available < 0.0) m.available = page * static_cast<double>(::sysconf(_SC_AVPHYS_PAGES));
  return m;
}

std::string describe_size(const SizeEstimate& size, const MachineMemory& memory) {
  return fmt::format("about {} grains ({} mobile, {} wall), about {} of memory; this machine has {} available of {}",
                     grouped(size.grains()), grouped(size.mobile_grains), grouped(size.wall_grains),
                     human_bytes(size.bytes()), human_bytes(memory.available), human_bytes(memory.total));
}

bool fits_in_memory(const SizeEstimate& size, const MachineMemory& memory) {
  return size.bytes() <= memory.available;
}

void require_fits_in_memory(const SizeEstimate& size, const MachineMemory& memory, const Scene& scene) {
  if (fits_in_memory(size, memory)) return;
  const auto& g = scene.silo.geometry;
  throw InputError(fmt::format(
      "the silo ({} orifices, L = {} d, thickness {} d, fill_height {} d) holds about {} grains and needs about {} "
      "of memory ({:.0f} bytes per grain), but this machine has {} available ({} in all): it cannot fit; make it "
      "smaller (silo.fill_height, silo.orifices, silo.spacing, silo.thickness) or run it on a larger machine",
      g.orifices, g.width(), g.thickness, scene.silo.fill_height, grouped(size.grains()), human_bytes(size.bytes()),
      kBytesPerGrain, human_bytes(memory.available), human_bytes(memory.total)));
}

int machine_cores() {
  cpu_set_t set;
  if (::sched_getaffinity(0, sizeof set, &set) == 0) return CPU_COUNT(&set);
  return std::max(1u, std::thread::hardware_concurrency());
}

void warn_if_more_threads_than_cores(int threads, std::ostream& log) {
  const int cores = machine_cores();
  if (threads > cores)
    log << fmt::format("jamix: warning: --threads {} is more than the {} cores this machine gives jamix: the threads "
                       "would wait for each other (slower, not faster); use at most --threads {}\n",
                       threads, cores, cores);
}

// ------------------------------------------------------------ how long

double default_grains_per_area(const Scene& scene) {
  const double p = scene.silo.polydispersity;
  if (scene.silo.geometry.is_2d()) {
    // Disks: packing fraction 0.82, <d^2> = 1 + p^2/3 for d uniform in [1-p, 1+p].
    return 0.82 / (std::numbers::pi / 4.0 * (1.0 + p * p / 3.0));
  }
  // Spheres across the thickness: packing fraction 0.6, <d^3> = 1 + p^2.
  return 0.6 * scene.silo.geometry.thickness / (std::numbers::pi / 6.0 * (1.0 + p * p));
}

double beverloo_area_flux(double D) {
  // docs/validation.md: W = 3.24 (D - 1.21 d)^(3/2) grains/tau for the 3 d thick
  // slot at k_n = 2e5 (D = 3..6 d), divided by the grains per d^2 of that slot
  // (packing fraction 0.6, polydispersity 0.15: 3.37 per d^2).
  constexpr double C = 3.24, k = 1.21;
  const double per_area = 0.6 * 3.0 / (std::numbers::pi / 6.0 * (1.0 + 0.15 * 0.15));
  return D > k ? C * std::pow(D - k, 1.5) / per_area : 0.0;
}

double estimated_discharge_time(const Scene& s) {
  if (s.duration) return *s.duration;
  const auto& g = s.silo.geometry;
  const double drop = s.drop ? *s.drop : s.protocol.switches * s.protocol.T;
  const double drop_rate = g.orifices * beverloo_area_flux(g.orifice_width) / g.width();  // [d/tau]
  return drop_rate > 0 ? drop / drop_rate : 1e9;
}

double estimated_cpu_seconds(const Scene& s, double speed) {
  const auto& g = s.silo.geometry;
  const double n = default_grains_per_area(s);
  const double grains = n * g.width() * s.silo.fill_height;
  return grains * (estimated_discharge_time(s) / s.time_step()) / speed;
}

namespace {
// Seconds in the unit a person reads at a glance.
std::string readable_seconds(double s) {
  if (s < 120.0) return fmt::format("{:.3g} s", s);
  if (s < 2.0 * 3600.0) return fmt::format("{:.3g} min", s / 60.0);
  if (s < 2.0 * 86400.0) return fmt::format("{:.3g} h", s / 3600.0);
  if (s < 2.0 * 365.25 * 86400.0) return fmt::format("{:.3g} days", s / 86400.0);
  return fmt::format("{:.3g} years", s / (365.25 * 86400.0));
}
}  // namespace

std::string describe_planned_discharge(const Scene& s) {
  std::string length;
  if (s.duration)
    length = fmt::format("{:g} tau (integration.duration)", *s.duration);
  else if (s.drop)
    length = fmt::format("a mean drop of {:g} d (integration.drop), about {:.3g} tau", *s.drop,
                         estimated_discharge_time(s));
  else
    length = fmt::format("{} switches of T = {:g} d (protocol.switches, protocol.T), about {:.3g} tau",
                         s.protocol.switches, s.protocol.T, estimated_discharge_time(s));
  return fmt::format("planned discharge: {}; about {} of CPU at {:g} grain-steps/s (the fill comes on top)", length,
                     readable_seconds(estimated_cpu_seconds(s)), kPlanningSpeed);
}

}  // namespace jamix::study
