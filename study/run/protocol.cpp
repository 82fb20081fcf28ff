#include "jamix/study/run/protocol.hpp"

#include <fmt/format.h>

namespace jamix::study {

Controller::Controller(const ProtocolDef& def) : def_(def), done_(def.schedule.size(), false) {}

void Controller::set_period(Valves& silo, int p) {
  // Even periods close the first orifice, odd ones the second: open first so
  // that both are never closed together.
  const int closed = def_.switch_orifices[p % 2], opened = def_.switch_orifices[(p + 1) % 2];
  silo.open_orifice(opened);
  silo.close_orifice(closed);
  period_ = p;
}

void Controller::start(Valves& silo) {
  if (def_.kind == ProtocolKind::Controlled) set_period(silo, 0);
  update(silo, 0.0, 0.0);
}

void Controller::update(Valves& silo, double t, double drop) {
  switch (def_.kind) {
    case ProtocolKind::Open:
    case ProtocolKind::Random:
      return;
    case ProtocolKind::Controlled: {
      if (def_.T <= 0.0) return;
      // Period p lasts from drop p T to (p + 1) T; at most one switch per sample.
      const int p = static_cast<int>(drop / def_.T);
      if (p > period_ && period_ + 1 < def_.switches) set_period(silo, period_ + 1);
      return;
    }
    case ProtocolKind::Schedule:
      for (std::size_t i = 0; i < def_.schedule.size(); ++i) {
        if (done_[i]) continue;
        const ScheduleEntry& e = def_.schedule[i];
        const bool due = e.time ? t >= *e.time : drop >= *e.drop;
        if (!due) continue;
        if (e.open) silo.open_orifice(e.orifice);
        else silo.close_orifice(e.orifice);
        done_[i] = true;
      }
      return;
  }
}

bool Controller::finished(double drop) const {
  // Ends once the last period has begun and the drop has reached switches x T. With T below a
  // sample's drop the periods lag the drop (one switch per sample), and ending on the drop
  // alone cut the last of them (13 of 14 periods for some realizations).
  return def_.kind == ProtocolKind::Controlled && def_.T > 0.0 && drop >= def_.switches * def_.T &&
         period_ + 1 >= def_.switches;
}

bool Controller::may_act_without_flow(double drop) const {
  if (def_.kind == ProtocolKind::Controlled)
    return def_.T > 0.0 && static_cast<int>(drop / def_.T) > period_ && period_ + 1 < def_.switches;
  if (def_.kind != ProtocolKind::Schedule) return false;
  for (std::size_t i = 0; i < def_.schedule.size(); ++i)
    if (!done_[i] && (def_.schedule[i].time || drop >= *def_.schedule[i].drop)) return true;
  return false;
}

std::string nothing_can_flow(const arches::JamMonitor& monitor, int orifices, const Controller& controller, double t,
                             double drop) {
  int jammed = 0, closed = 0;
  for (int k = 1; k <= orifices; ++k) {
    const arches::OrificeState s = monitor.state(k);
    jammed += s == arches::OrificeState::Jammed;
    closed += s == arches::OrificeState::ValveClosed;
  }
  if (jammed == orifices) return fmt::format("every orifice jammed (t = {:.2f} tau): nothing flows any more", t);
  if (jammed > 0 && jammed + closed == orifices && !controller.may_act_without_flow(drop))
    return fmt::format("every open orifice jammed and the other {} closed by the protocol, whose valves move only as "
                       "grains flow (t = {:.2f} tau): nothing flows any more",
                       closed, t);
  return "";
}

nlohmann::json Controller::save() const { return {{"period", period_}, {"done", done_}}; }

void Controller::restore(const nlohmann::json& j) {
  period_ = j.at("period").get<int>();
  done_ = j.at("done").get<std::vector<bool>>();
}

}  // namespace jamix::study
