#pragma once
// A snapshot of the grains at one instant, as written to and read from
// LAMMPS-style text dumps (`ITEM: ATOMS id type x y z radius ...`). Analyzers
// (arches, mixing, mapping) work on snapshots, so LAMMPS's own dumps feed them
// unchanged.
#include <array>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "jamix/dem/vec3.hpp"

namespace jamix::dem {

/// Dump type of a grain: LAMMPS convention used by jamix's exported decks.
enum class DumpType : int {
  Mobile = 1,  ///< a grain that moves (may be frozen for a while by a valve)
  Frozen = 2,  ///< a wall or floor grain that never moves
};

struct Snapshot {
  std::int64_t timestep = 0;  ///< step number written in the dump
  double time = 0.0;          ///< [tau] simulated time, when known (jamix dumps write it)
  Vec3 box_lo{0, 0, 0};       ///< [d] lower box corner
  Vec3 box_hi{0, 0, 0};       ///< [d] upper box corner
  std::array<bool, 3> periodic{false, false, false};  ///< per axis, from the BOX BOUNDS flags

  std::vector<std::int64_t> id;  ///< stable grain id
  std::vector<int> type;         ///< DumpType as int (1 mobile, 2 frozen)
  std::vector<Vec3> position;    ///< [d]
  std::vector<double> radius;    ///< [d]
  std::vector<Vec3> velocity;    ///< [d/tau]; zeros when the dump has no vx vy vz
  std::vector<int> color;        ///< colour band (0-based); -1 when the dump has no `color`
  bool has_velocity = false;
  bool has_color = false;

  std::size_t size() const { return id.size(); }
  bool is_frozen(std::size_t i) const { return type[i] == static_cast<int>(DumpType::Frozen); }
};

/// Writes one frame: id type x y z radius vx vy vz color (full precision).
void write_lammps_dump(std::ostream& out, const Snapshot& snap);

/// Reads the first frame of a LAMMPS text dump. Requires the columns id, type,
/// x y z (or xu yu zu) and radius; optional vx vy vz and color. Throws
/// InputError naming the file position and the missing column.
Snapshot read_lammps_dump(std::istream& in, const std::string& source_name = "dump");
Snapshot read_lammps_dump_file(const std::string& path);

}  // namespace jamix::dem
